//! Transport benchmark of the plant daemon. Prints a Markdown table and names the machine.
//!
//! * **Command → state latency** (lockstep `PlantClient::step`: send the command for step k,
//!   receive the state of step k+1) over iceoryx2 and zenoh, each beside a **bare ping-pong** of
//!   the same middleware between the same two processes (echo in a callback / on an event), and
//!   the ratio. The four paths run one after the other in `--rounds` rounds (fresh processes
//!   each), pooled; the per-round ratios show how much the host moved between runs.
//! * **Lockstep steps per second** over each transport (the same runs).
//! * **CPU of the plant process at 1 kHz free-running** with one subscriber on each transport
//!   (and each alone, and none), from `/proc/<pid>/stat` (utime + stime) over a fixed window.
//!
//! The plant (and the echo peers) run in child processes: this binary re-executes itself with
//! `--child ...`. The model is the bundled male-uav one (assembled and cached on first use).
//!
//! ```text
//! cargo run --release --bin bench_transport [-- --steps 5000 --rounds 5 --cpu-secs 5]
//! ```

use std::io::{BufRead, BufReader, Write};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use aeroplant::daemon::{Daemon, RunArgs};
use aeroplant_proto::client::{
    hermetic_config, iox2_config, open_session, Iox2Options, Iox2Transport, PlantClient, Transport, ZenohOptions,
    ZenohTransport,
};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::prelude::*;
use zenoh::handlers::RingChannel;
use zenoh::Wait;

const TIMEOUT: Duration = Duration::from_secs(10);

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.windows(2).find(|w| w[0] == name).and_then(|w| w[1].parse().ok()).unwrap_or(default)
}

fn free_port(from: u16) -> u16 {
    (from..60000).find(|p| std::net::TcpListener::bind(("127.0.0.1", *p)).is_ok()).unwrap_or(from)
}

// ---------------------------------------------------------------------------------------------
// Children.

/// A child process. On drop its stdin is closed (the child then shuts down cleanly, removing
/// its iceoryx2 resources); it is killed if it has not exited within 5 s.
struct ChildProc(Child);

impl Drop for ChildProc {
    fn drop(&mut self) {
        drop(self.0.stdin.take());
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn_child(args: &[&str]) -> Result<ChildProc> {
    let exe = std::env::current_exe()?;
    let mut c = Command::new(exe)
        .arg("--child")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()?;
    let out = c.stdout.take().ok_or_else(|| anyhow!("child stdout"))?;
    let mut line = String::new();
    BufReader::new(out).read_line(&mut line)?;
    if !line.starts_with("ready") {
        bail!("child {args:?} did not start: {line:?}");
    }
    Ok(ChildProc(c))
}

fn wait_stdin_closed() {
    let mut s = String::new();
    while std::io::stdin().read_line(&mut s).map(|n| n > 0).unwrap_or(false) {
        s.clear();
    }
}

fn bench_config() -> Result<std::path::PathBuf> {
    let p = std::env::temp_dir().join(format!("aeroplant-bench-{}.toml", std::process::id()));
    std::fs::write(&p, "rate_hz = 1000.0\nallow_unstable = true\n[watchdog]\npolicy = \"hold-last\"\n")?;
    Ok(p)
}

/// `--child plant MODE ID PORT PREFIX TRANSPORTS(z|i|zi|-)`
fn child_plant(a: &[String]) -> Result<()> {
    let [mode, id, port, prefix, tr] = a else { bail!("plant child args") };
    let cfg = bench_config()?;
    let args = RunArgs {
        config: Some(cfg.clone()),
        mode: Some(mode.clone()),
        plant_id: Some(id.clone()),
        zenoh_listen: if tr.contains('z') { vec![format!("tcp/127.0.0.1:{port}")] } else { vec![] },
        no_zenoh: !tr.contains('z'),
        iox2_prefix: tr.contains('i').then(|| prefix.clone()),
        no_iceoryx2: !tr.contains('i'),
        status_hz: 4.0,
        control_timeout_ms: 2000,
        ..RunArgs::default()
    };
    let d = Daemon::start(&args)?;
    let _ = std::fs::remove_file(cfg);
    println!("ready");
    std::io::stdout().flush()?;
    wait_stdin_closed();
    d.stop()?;
    Ok(())
}

/// `--child zecho PORT`: zenoh peer listening on PORT, echoes bench/ping → bench/pong.
fn child_zecho(a: &[String]) -> Result<()> {
    let [port] = a else { bail!("zecho args") };
    let c = hermetic_config("peer", &[format!("tcp/127.0.0.1:{port}")], &[], None)?;
    let s = open_session(c, TIMEOUT)?;
    let pong = s
        .declare_publisher("aeroplant-bench/pong")
        .express(true)
        .priority(zenoh::qos::Priority::RealTime)
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    let _sub = s
        .declare_subscriber("aeroplant-bench/ping")
        .callback(move |sample| {
            let _ = pong.put(sample.payload().clone()).wait();
        })
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    println!("ready");
    std::io::stdout().flush()?;
    wait_stdin_closed();
    Ok(())
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("aeroplant.bench.Ping")]
#[repr(C)]
struct Ping {
    seq: u64,
    pad: [u64; 8],
}

fn iox_node(prefix: &str) -> Result<Node<ipc::Service>> {
    let cfg = iox2_config(Some(prefix))?;
    NodeBuilder::new()
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("{e:?}"))
}

type PingPorts = (
    iceoryx2::port::publisher::Publisher<ipc::Service, Ping, ()>,
    iceoryx2::port::notifier::Notifier<ipc::Service>,
    iceoryx2::port::subscriber::Subscriber<ipc::Service, Ping, ()>,
    iceoryx2::port::listener::Listener<ipc::Service>,
);

fn ping_ports(node: &Node<ipc::Service>, out: &str, inp: &str) -> Result<PingPorts> {
    let e = |e: &dyn std::fmt::Debug| anyhow!("{e:?}");
    let o = node
        .service_builder(&ServiceName::new(out).map_err(|x| e(&x))?)
        .publish_subscribe::<Ping>()
        .open_or_create()
        .map_err(|x| e(&x))?;
    let oe =
        node.service_builder(&ServiceName::new(out).map_err(|x| e(&x))?).event().open_or_create().map_err(|x| e(&x))?;
    let i = node
        .service_builder(&ServiceName::new(inp).map_err(|x| e(&x))?)
        .publish_subscribe::<Ping>()
        .open_or_create()
        .map_err(|x| e(&x))?;
    let ie =
        node.service_builder(&ServiceName::new(inp).map_err(|x| e(&x))?).event().open_or_create().map_err(|x| e(&x))?;
    Ok((
        o.publisher_builder().create().map_err(|x| e(&x))?,
        oe.notifier_builder().create().map_err(|x| e(&x))?,
        i.subscriber_builder().create().map_err(|x| e(&x))?,
        ie.listener_builder().create().map_err(|x| e(&x))?,
    ))
}

/// `--child iecho PREFIX`: iceoryx2 echo, event-driven (like the client's state wait).
fn child_iecho(a: &[String]) -> Result<()> {
    let [prefix] = a else { bail!("iecho args") };
    let node = iox_node(prefix)?;
    let (pubr, notif, sub, listen) = ping_ports(&node, "aeroplant-bench/pong", "aeroplant-bench/ping")?;
    println!("ready");
    std::io::stdout().flush()?;
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    std::thread::spawn(move || {
        wait_stdin_closed();
        let _ = tx.send(());
    });
    while rx.try_recv().is_err() {
        let _ = listen.timed_wait(|_| {}, Duration::from_millis(50));
        while let Ok(Some(s)) = sub.receive() {
            let _ = pubr.send_copy(*s);
            let _ = notif.notify();
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Measurements.

#[derive(Debug, Clone, Copy, Default)]
struct Lat {
    p50: f64,
    p90: f64,
    p99: f64,
    max: f64,
    per_s: f64,
}

/// Round-trip times of one path, µs, and the wall time they took (pooled over the rounds).
#[derive(Default)]
struct Samples {
    v: Vec<f64>,
    total: Duration,
}

impl Samples {
    fn add(&mut self, (v, total): (Vec<f64>, Duration)) -> f64 {
        let p50 = summarize(v.clone(), total).p50;
        self.v.extend(v);
        self.total += total;
        p50
    }
    fn lat(&self) -> Lat {
        summarize(self.v.clone(), self.total)
    }
}

fn summarize(mut v: Vec<f64>, total: Duration) -> Lat {
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| v[((v.len() as f64 - 1.0) * p).round() as usize];
    Lat {
        p50: q(0.5),
        p90: q(0.9),
        p99: q(0.99),
        max: *v.last().unwrap_or(&0.0),
        per_s: v.len() as f64 / total.as_secs_f64(),
    }
}

fn lockstep<T: Transport>(t: T, steps: usize) -> Result<(Vec<f64>, Duration)> {
    let mut c = PlantClient::connect(t, TIMEOUT)?;
    let u = vec![0.0; c.info().surfaces.len()];
    for _ in 0..steps / 10 {
        c.step(&u)?;
    }
    let mut v = Vec::with_capacity(steps);
    let t0 = Instant::now();
    for _ in 0..steps {
        let s = Instant::now();
        c.step(&u)?;
        v.push(s.elapsed().as_secs_f64() * 1e6);
    }
    Ok((v, t0.elapsed()))
}

fn zenoh_pingpong(port: u16, n: usize) -> Result<(Vec<f64>, Duration)> {
    let c = hermetic_config("client", &[], &[format!("tcp/127.0.0.1:{port}")], None)?;
    let s = open_session(c, TIMEOUT)?;
    let pong =
        s.declare_subscriber("aeroplant-bench/pong").with(RingChannel::new(16)).wait().map_err(|e| anyhow!("{e}"))?;
    let ping = s
        .declare_publisher("aeroplant-bench/ping")
        .express(true)
        .priority(zenoh::qos::Priority::RealTime)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    let deadline = Instant::now() + TIMEOUT;
    while !ping.matching_status().wait().map(|m| m.matching()).unwrap_or(false) {
        if Instant::now() > deadline {
            bail!("zenoh echo not matching");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(100));
    let payload = vec![0u8; 72]; // a Command with 4 deflections
    let mut v = Vec::with_capacity(n);
    let mut t0 = Instant::now();
    for i in 0..n + n / 10 {
        if i == n / 10 {
            t0 = Instant::now();
            v.clear();
        }
        let s0 = Instant::now();
        ping.put(payload.clone()).wait().map_err(|e| anyhow!("{e}"))?;
        pong.handler().recv_timeout(TIMEOUT).map_err(|e| anyhow!("{e}"))?.ok_or_else(|| anyhow!("pong timeout"))?;
        v.push(s0.elapsed().as_secs_f64() * 1e6);
    }
    let total = t0.elapsed();
    drop((pong, ping));
    aeroplant_proto::client::close_bounded(s, Duration::from_secs(2));
    Ok((v, total))
}

fn iox2_pingpong(prefix: &str, n: usize) -> Result<(Vec<f64>, Duration)> {
    let node = iox_node(prefix)?;
    let (pubr, notif, sub, listen) = ping_ports(&node, "aeroplant-bench/ping", "aeroplant-bench/pong")?;
    std::thread::sleep(Duration::from_millis(100));
    let mut v = Vec::with_capacity(n);
    let mut t0 = Instant::now();
    let mut i = 0usize;
    while i < n + n / 10 {
        if i == n / 10 {
            t0 = Instant::now();
            v.clear();
        }
        let s0 = Instant::now();
        pubr.send_copy(Ping { seq: i as u64, pad: [0; 8] }).map_err(|e| anyhow!("{e:?}"))?;
        notif.notify().map_err(|e| anyhow!("{e:?}"))?;
        let deadline = Instant::now() + Duration::from_millis(200);
        let mut got = false;
        while !got && Instant::now() < deadline {
            while let Ok(Some(s)) = sub.receive() {
                got |= s.seq == i as u64;
            }
            if !got {
                let _ = listen.timed_wait(|_| {}, Duration::from_millis(20));
            }
        }
        if got {
            v.push(s0.elapsed().as_secs_f64() * 1e6);
            i += 1;
        } // else: the echo was not connected yet; resend
    }
    Ok((v, t0.elapsed()))
}

fn proc_cpu_ticks(pid: u32) -> Result<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    let rest = s.rsplit_once(')').map(|x| x.1).ok_or_else(|| anyhow!("stat"))?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // After ")": state(0) ppid(1) ... utime = field 14 → index 11, stime → 12.
    Ok(f.get(11).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0)
        + f.get(12).and_then(|x| x.parse::<u64>().ok()).unwrap_or(0))
}

/// CPU % (of one core) of a free-running 1 kHz plant with one subscriber per enabled transport.
fn cpu(transports: &str, secs: f64, base_port: u16) -> Result<(f64, u64)> {
    let id = format!("bench-cpu-{}-{}", transports.replace('-', "none"), std::process::id());
    let port = free_port(base_port);
    let prefix = format!("iox2b{}{}_", std::process::id(), transports.replace('-', "n"));
    let child = spawn_child(&["plant", "free_running", &id, &port.to_string(), &prefix, transports])?;
    let pid = child.0.id();
    let mut z = if transports.contains('z') {
        Some(ZenohTransport::open(&id, &ZenohOptions::client(&format!("tcp/127.0.0.1:{port}")))?)
    } else {
        None
    };
    let mut i = if transports.contains('i') {
        Some(Iox2Transport::open(&id, &Iox2Options { prefix: Some(prefix.clone()), ..Iox2Options::default() })?)
    } else {
        None
    };
    std::thread::sleep(Duration::from_millis(500));
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let c0 = proc_cpu_ticks(pid)?;
    let t0 = Instant::now();
    let mut received = 0u64;
    while t0.elapsed().as_secs_f64() < secs {
        if let Some(z) = z.as_mut() {
            while z.recv_state(Duration::ZERO)?.is_some() {
                received += 1;
            }
        }
        if let Some(i) = i.as_mut() {
            while i.recv_state(Duration::ZERO)?.is_some() {
                received += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let c1 = proc_cpu_ticks(pid)?;
    let el = t0.elapsed().as_secs_f64();
    drop((z, i));
    drop(child);
    Ok(((c1 - c0) as f64 / hz / el * 100.0, received))
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    if args.first().map(String::as_str) == Some("--child") {
        return match args.get(1).map(String::as_str) {
            Some("plant") => child_plant(&args[2..]),
            Some("zecho") => child_zecho(&args[2..]),
            Some("iecho") => child_iecho(&args[2..]),
            o => bail!("unknown child {o:?}"),
        };
    }
    let steps: usize = arg(&args, "--steps", 5000);
    let rounds: usize = arg(&args, "--rounds", 5usize).max(1);
    let cpu_secs: f64 = arg(&args, "--cpu-secs", 5.0);
    let pid = std::process::id();
    let base = 17000 + (pid % 20000) as u16;

    println!("# aeroplant transport benchmark");
    println!();
    println!("machine: {}", aeroplant::bench_util::machine());
    println!("build: {}", if cfg!(debug_assertions) { "debug (use --release for numbers)" } else { "release" });
    println!(
        "model: bundled male-uav, aeroelastic, 6 elastic modes; plant in a child process; {steps} round trips per path in {rounds} rounds"
    );
    println!();

    // Latency and lockstep rate over each transport, and the bare ping-pongs: `rounds` rounds,
    // each running the four paths one after the other (each alone on the machine, in fresh
    // processes), so that a slow spell of the host falls on plant and bare paths alike.
    let per_round = steps.div_ceil(rounds);
    let (mut z, mut i, mut zb, mut ib) =
        (Samples::default(), Samples::default(), Samples::default(), Samples::default());
    let (mut z_ratios, mut i_ratios) = (Vec::new(), Vec::new());
    for round in 0..rounds {
        let port = free_port(base);
        let prefix = format!("iox2b{pid}l{round}_");
        let id = format!("bench-lock-{pid}-{round}");
        let plant =
            spawn_child(&["plant", "lockstep", &id, &port.to_string(), &prefix, "zi"]).context("plant child")?;
        let zp50 = z.add(lockstep(
            ZenohTransport::open(&id, &ZenohOptions::client(&format!("tcp/127.0.0.1:{port}")))?,
            per_round,
        )?);
        let ip50 = i.add(lockstep(
            Iox2Transport::open(&id, &Iox2Options { prefix: Some(prefix.clone()), ..Default::default() })?,
            per_round,
        )?);
        drop(plant);
        let eport = free_port(port + 1);
        let zecho = spawn_child(&["zecho", &eport.to_string()])?;
        z_ratios.push(zp50 / zb.add(zenoh_pingpong(eport, per_round)?));
        drop(zecho);
        let eprefix = format!("iox2b{pid}e{round}_");
        let iecho = spawn_child(&["iecho", &eprefix])?;
        i_ratios.push(ip50 / ib.add(iox2_pingpong(&eprefix, per_round)?));
        drop(iecho);
    }
    let (z, i, zb, ib) = (z.lat(), i.lat(), zb.lat(), ib.lat());
    let range = |r: &[f64]| {
        let (lo, hi) = r.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        format!("{lo:.1}–{hi:.1}×")
    };

    println!("## command → state latency (lockstep step round trip), µs");
    println!();
    println!("| path | p50 | p90 | p99 | max | ratio p50 vs bare | ratio per round ({rounds}) |");
    println!("|---|---|---|---|---|---|---|");
    let row = |name: &str, l: &Lat, bare: Option<(&Lat, &[f64])>| {
        let (r, rr) =
            bare.map_or(("—".to_string(), "—".to_string()), |(b, r)| (format!("{:.1}×", l.p50 / b.p50), range(r)));
        println!("| {name} | {:.1} | {:.1} | {:.1} | {:.0} | {r} | {rr} |", l.p50, l.p90, l.p99, l.max);
    };
    row("iceoryx2: plant lockstep step", &i, Some((&ib, &i_ratios)));
    row("iceoryx2: bare ping-pong (event-driven echo)", &ib, None);
    row("zenoh: plant lockstep step", &z, Some((&zb, &z_ratios)));
    row("zenoh: bare ping-pong (callback echo)", &zb, None);
    println!();
    println!("## lockstep steps per second (one controller, back to back)");
    println!();
    println!("| transport | steps/s | bare ping-pongs/s |");
    println!("|---|---|---|");
    println!("| iceoryx2 | {:.0} | {:.0} |", i.per_s, ib.per_s);
    println!("| zenoh | {:.0} | {:.0} |", z.per_s, zb.per_s);
    println!();

    println!("## CPU of the plant process, 1 kHz free-running, {cpu_secs} s window (/proc/<pid>/stat)");
    println!();
    println!("| subscribers | CPU (% of one core) | states received |");
    println!("|---|---|---|");
    for (tr, name) in
        [("-", "none (no transports)"), ("z", "1 zenoh"), ("i", "1 iceoryx2"), ("zi", "1 zenoh + 1 iceoryx2")]
    {
        let (pct, n) = cpu(tr, cpu_secs, base + 100)?;
        println!("| {name} | {pct:.1} | {n} |");
    }
    // Every child has exited: the per-domain iceoryx2 management segments (persistent by design)
    // of this run's prefixes can go.
    if let Ok(rd) = std::fs::read_dir("/dev/shm") {
        let mine = format!("iox2b{pid}");
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(&mine) && name.ends_with(".global_mgmt") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    println!();
    println!("Ratios compare the plant path (decode, admission, slot, runtime wake-up, step, publish) with a");
    println!("bare echo of the same middleware. The lockstep runtime is woken on arrival: its real-time");
    println!("thread blocks on the iceoryx2 command event's listener, and zenoh's subscriber callback rings a");
    println!("doorbell that notifies the same event (one wake-up either way), with a 1 ms bounded wait as the");
    println!("fallback. In lockstep the real-time thread puts the zenoh state itself (no hand-off to the");
    println!("I/O thread), so the plant path has one thread wake-up more than the bare echo, not two.");
    Ok(())
}
