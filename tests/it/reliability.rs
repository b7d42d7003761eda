//! Reliability of the running plant: faults, floods, load
//! and soak, against the real `aeroplant run` binary over both transports.
//!
//! * Controller killed with SIGKILL: the watchdog takes over within one timeout, a new
//!   controller takes over after it (zenoh and iceoryx2 controllers, each a separate process:
//!   this test binary re-run as [`child_controller`]).
//! * Plant killed with SIGKILL and started again: the stale iceoryx2 node is cleaned, clients on
//!   both transports that stayed up reconnect, and fresh clients open without errors.
//! * SIGTERM: the CSV and MCAP recordings are complete (one row per step) and no shared memory
//!   is left.
//! * Bad messages of every kind in a free-running plant: counted, and the plant keeps its rate.
//! * Load: commands at 10× the plant rate, ten subscribers per transport, RSS bounded, latest
//!   wins. `AEROPLANT_LOAD_SECS` (default 60) sets the duration.
//! * Soak: lockstep steps with exact sim time and flat RSS; 20 000 steps in the normal suite,
//!   10⁶ in the ignored [`soak_lockstep_million_steps`] (`AEROPLANT_SOAK_STEPS` overrides).
//!
//! Figures (RSS, takeover time, rates) are printed with `--nocapture`; the assertions are on
//! counts and on bounds wide enough for a loaded 2-core CI machine.

use std::path::Path;
use std::process::Command as Cmd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::harness::{
    daemon_args, fixture, iox2_client as iox2, start_daemon, stop_daemon as stop, zenoh_client as zenoh, Names, Proc,
    TIMEOUT,
};
use aeroplant_proto::client::{
    monotonic_ns, Iox2Options, Iox2Transport, Malformed, PlantClient, Transport, ZenohOptions, ZenohTransport,
};
use aeroplant_proto::{flags, Command, State};

const CHILD: &str = "AEROPLANT_TEST_CHILD";

/// The tests of this file run one at a time: each starts daemons and assertions on rates and
/// RSS must not compete with the load test's two plants and forty clients.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The bundled model's channels are its four surfaces and the engine's throttle: the tests'
/// commands hold the throttle about the case's trim throttle (0.479).
const THROTTLE: f64 = 0.5;

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn iox2_opts(n: &Names, observer: bool) -> Iox2Options {
    Iox2Options { prefix: Some(n.prefix.clone()), observer, ..Iox2Options::default() }
}

fn boxed(kind: &str, n: &Names) -> PlantClient<Box<dyn Transport>> {
    let t: Box<dyn Transport> = match kind {
        "zenoh" => Box::new(ZenohTransport::open(&n.plant_id, &ZenohOptions::client(&n.endpoint())).expect("zenoh")),
        _ => Box::new(Iox2Transport::open(&n.plant_id, &iox2_opts(n, false)).expect("iceoryx2")),
    };
    PlantClient::connect(t, TIMEOUT).expect("connect")
}

/// Resident set size of `pid`, KiB (VmRSS).
fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

fn pid(p: &Proc) -> u32 {
    p.child.as_ref().expect("running").id()
}

fn start(n: &Names, config: &str, mode: &str, extra: &[&str]) -> Proc {
    let mut args = daemon_args(n, mode);
    args[1] = fixture(config).to_string_lossy().into_owned();
    args.extend(extra.iter().map(|s| s.to_string()));
    start_daemon(&n.plant_id, &args)
}

fn env_u64(key: &str, default: u64) -> u64 {
    std::env::var(key).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Number of (alive, dead) iceoryx2 nodes of the domain `prefix`.
fn iox2_nodes(prefix: &str) -> (usize, usize) {
    use iceoryx2::prelude::*;
    let cfg = aeroplant_proto::client::iox2_config(Some(prefix)).expect("config");
    let (mut alive, mut dead) = (0, 0);
    let _ = Node::<ipc::Service>::list(&cfg, |s| {
        match s {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(_) => dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    });
    (alive, dead)
}

/// Not a test on its own: the controller process of the fault tests (this binary re-run with
/// `AEROPLANT_TEST_CHILD=zenoh|iceoryx2`). It commands `AEROPLANT_TEST_DEFL` rad on the two
/// ailerons at 200 Hz until it is killed (or after 120 s). Without the variable it returns.
#[test]
fn child_controller() {
    let Ok(kind) = std::env::var(CHILD) else { return };
    let v = |k: &str| std::env::var(k).unwrap_or_else(|_| panic!("{k} not set"));
    let n = Names {
        plant_id: v("AEROPLANT_TEST_PLANT"),
        prefix: v("AEROPLANT_TEST_PREFIX"),
        port: v("AEROPLANT_TEST_PORT").parse().unwrap(),
    };
    let d: f64 = v("AEROPLANT_TEST_DEFL").parse().unwrap();
    let mut c = boxed(&kind, &n);
    let u = [d, d, 0.0, 0.0, THROTTLE];
    c.send(&u).expect("first command");
    println!("child: ready seq={}", c.peek_seq());
    let end = Instant::now() + Duration::from_secs(120);
    while Instant::now() < end {
        c.send(&u).expect("command");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn spawn_child(kind: &str, n: &Names, defl: f64) -> Proc {
    let mut cmd = Cmd::new(std::env::current_exe().expect("test binary"));
    cmd.args(["reliability::child_controller", "--exact", "--nocapture", "--test-threads", "1"])
        .env(CHILD, kind)
        .env("AEROPLANT_TEST_PLANT", &n.plant_id)
        .env("AEROPLANT_TEST_PREFIX", &n.prefix)
        .env("AEROPLANT_TEST_PORT", n.port.to_string())
        .env("AEROPLANT_TEST_DEFL", defl.to_string());
    let mut p = Proc::spawn(&format!("controller-{kind}"), cmd, Duration::from_secs(150));
    p.wait_line("child: ready", Duration::from_secs(60));
    p
}

fn near(s: &State, i: usize, v: f64) -> bool {
    (s.values[i] - v).abs() < 2e-3
}

/// SIGKILL of a commanding controller: the watchdog trips within one timeout of the kill and
/// returns the surfaces to trim; a new controller then takes over (no duplicate rejections:
/// it continues the seq numbering from the plant's `cmd_seq_applied`).
fn controller_sigkill(kind: &str) {
    let _serial = serial();
    const TIMEOUT_MS: f64 = 100.0; // plant_watchdog.toml
    let n = Names::new(&format!("rel_kill_ctl_{kind}"));
    let d = start(&n, "plant_watchdog.toml", "free_running", &[]);
    let mut obs = zenoh(&n);
    let ail = obs.output("delta_aileron_L").expect("delta_aileron_L");
    let dt_ms = obs.info().dt_s * 1e3;

    let mut c1 = spawn_child(kind, &n, 0.05);
    obs.wait_state(|s| !s.has(flags::WATCHDOG) && near(s, ail, 0.05), TIMEOUT).expect("first controller in command");
    let t_kill = monotonic_ns();
    c1.signal(libc::SIGKILL);
    let (code, _, _) = c1.wait_exit(Duration::from_secs(10));
    assert_eq!(code, None, "killed by a signal");
    let tripped = obs.wait_state(|s| s.has(flags::WATCHDOG), TIMEOUT).expect("watchdog trips");
    let takeover_ms = tripped.wall_time_ns.saturating_sub(t_kill) as f64 * 1e-6;
    eprintln!("{kind}: watchdog tripped {takeover_ms:.1} ms after SIGKILL (timeout {TIMEOUT_MS} ms, dt {dt_ms} ms)");
    assert!(
        takeover_ms <= TIMEOUT_MS + 2.0 * dt_ms + 40.0,
        "{kind}: watchdog took {takeover_ms:.1} ms after the kill (timeout {TIMEOUT_MS} ms)"
    );
    obs.wait_state(|s| s.has(flags::WATCHDOG) && near(s, ail, 0.0), TIMEOUT).expect("return to trim");

    let mut c2 = spawn_child(kind, &n, -0.03);
    let s = obs.wait_state(|s| !s.has(flags::WATCHDOG) && near(s, ail, -0.03), TIMEOUT).expect("new controller");
    assert!(s.cmd_seq_applied > tripped.cmd_seq_applied);
    let st = obs.status().expect("status");
    assert_eq!(st.counters.rejected_duplicate, 0, "{kind}: the new controller continued the numbering");
    assert!(!st.watchdog_active);
    c2.signal(libc::SIGKILL);
    let _ = c2.wait_exit(Duration::from_secs(10));
    drop(obs);
    let out = stop(d, libc::SIGTERM);
    assert!(out.contains("stopped (SIGTERM)"), "{out}");
    crate::harness::remove_global_mgmt(&n.prefix);
}

#[test]
fn controller_sigkill_zenoh() {
    controller_sigkill("zenoh");
}

#[test]
fn controller_sigkill_iceoryx2() {
    controller_sigkill("iceoryx2");
}

/// SIGKILL of the plant, then a restart with the same names: the dead plant node is cleaned
/// up by the new plant, the clients that stayed up see the new boot id and step again, and
/// fresh clients open without IncompatibleTypes or corrupted-state errors.
#[test]
fn plant_sigkill_and_restart() {
    let _serial = serial();
    let n = Names::new("rel_kill_plant");
    let mut d1 = start(&n, "plant.toml", "lockstep", &[]);
    let mut z = zenoh(&n);
    let mut i = iox2(&n);
    let u = [0.0, 0.0, 0.01, 0.01, THROTTLE];
    for _ in 0..20 {
        z.step(&u).expect("zenoh step");
    }
    let s_old = i.wait_state(|s| s.step_index == 20, TIMEOUT).expect("iceoryx2 sees step 20");
    let old_boot = s_old.boot_id;

    d1.signal(libc::SIGKILL);
    let (code, _, _) = d1.wait_exit(Duration::from_secs(10));
    assert_eq!(code, None);
    let (_, dead) = iox2_nodes(&n.prefix);
    assert!(dead >= 1, "the killed plant leaves dead nodes behind ({dead})");

    let d2 = start(&n, "plant.toml", "lockstep", &[]);
    let (alive, dead) = iox2_nodes(&n.prefix);
    assert_eq!(dead, 0, "the restarted plant cleaned the dead nodes ({alive} alive)");

    // The clients that stayed up: a new boot id, then stepping again from step 0.
    for (name, c) in [("zenoh", &mut z as &mut dyn Stepper), ("iceoryx2", &mut i as &mut dyn Stepper)] {
        let s = c.resync(old_boot).unwrap_or_else(|e| panic!("{name} after the plant restart: {e}"));
        assert_ne!(s.boot_id, old_boot);
        let k = s.step_index;
        let s2 = c.step_once(&u).unwrap_or_else(|e| panic!("{name} step after restart: {e}"));
        assert_eq!(s2.step_index, k + 1, "{name}");
        assert_eq!(s2.sim_time_ns, s2.step_index * 1_000_000);
    }
    // Fresh clients.
    let mut z2 = zenoh(&n);
    let mut i2 = iox2(&n);
    let k = z2.latest_state(TIMEOUT).expect("state").step_index;
    assert_eq!(i2.step(&u).expect("fresh iceoryx2 step").step_index, k + 1);
    z2.wait_state(|s| s.step_index == k + 1, TIMEOUT).expect("zenoh sees the iceoryx2 step");
    assert_eq!(z2.step(&u).expect("fresh zenoh step").step_index, k + 2);
    drop((z, i, z2, i2));
    stop(d2, libc::SIGTERM);
    let left = crate::harness::iox2_leftovers(&n.prefix);
    assert!(left.is_empty(), "{left:?}");
    crate::harness::remove_global_mgmt(&n.prefix);
}

/// What `plant_sigkill_and_restart` needs of a client, over either transport.
trait Stepper {
    /// Waits for a state of another boot than `old_boot`, then re-reads Info.
    fn resync(&mut self, old_boot: u64) -> Result<State, String>;
    fn step_once(&mut self, u: &[f64]) -> Result<State, String>;
}

impl<T: Transport> Stepper for PlantClient<T> {
    fn resync(&mut self, old_boot: u64) -> Result<State, String> {
        self.wait_state(|s| s.boot_id != old_boot, TIMEOUT).map_err(|e| e.to_string())?;
        self.refresh_info().map_err(|e| e.to_string())?;
        // The newest state (the other client may have stepped meanwhile).
        self.latest_state(TIMEOUT).map_err(|e| e.to_string())
    }
    fn step_once(&mut self, u: &[f64]) -> Result<State, String> {
        self.step(u).map_err(|e| e.to_string())
    }
}

/// SIGTERM while recording: the CSV has one row per step taken (plus the header and the
/// initial condition), the MCAP file is complete, and no shared memory is left.
#[test]
fn sigterm_flushes_the_recording() {
    let _serial = serial();
    let n = Names::new("rel_sigterm_rec");
    let dir = std::env::temp_dir().join(format!("aeroplant-rec-{}", n.plant_id));
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, mcap) = (dir.join("run.csv"), dir.join("run.mcap"));
    let d =
        start(&n, "plant.toml", "free_running", &["--csv", csv.to_str().unwrap(), "--mcap", mcap.to_str().unwrap()]);
    let mut c = iox2(&n);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1500) {
        c.send(&[0.0, 0.0, 0.02, 0.02]).expect("send");
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(c);
    let out = stop(d, libc::SIGTERM);
    let steps: u64 = out
        .split(") at step ")
        .nth(1)
        .and_then(|r| r.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no step count in {out}"));
    assert!(steps > 100, "{out}");
    let rows = std::fs::read_to_string(&csv).expect("csv").lines().count() as u64;
    let rec = rows - 1; // header
    assert!(rec == steps || rec == steps + 1, "CSV rows {rec} for {steps} steps");
    let messages = mcap_message_count(&mcap, "/aeroplant/state");
    assert_eq!(messages, rec, "MCAP state messages = CSV rows");
    eprintln!("SIGTERM after {steps} steps: {rec} CSV rows, {messages} MCAP messages");
    assert!(crate::harness::iox2_leftovers(&n.prefix).is_empty());
    crate::harness::remove_global_mgmt(&n.prefix);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Messages on `topic` in a complete MCAP file.
fn mcap_message_count(p: &Path, topic: &str) -> u64 {
    let bytes = std::fs::read(p).expect("mcap");
    let mut n = 0;
    for m in mcap::MessageStream::new(&bytes).expect("complete MCAP (magic, footer)") {
        if m.expect("message").channel.topic == topic {
            n += 1;
        }
    }
    n
}

/// Every kind of bad message on both transports at once, against a free-running plant at
/// 500 Hz: each kind is counted, and the plant keeps stepping at its rate meanwhile (its
/// step count over its own wall clock). The plant runs with `overrun_policy = "catch-up"`, so
/// a tick the 2-core host preempts past one period runs late rather than being dropped: the
/// rate measures the stepping loop's throughput under the flood, not the host's scheduling.
#[test]
fn bad_messages_do_not_stop_a_free_running_plant() {
    let _serial = serial();
    let n = Names::new("rel_bad_free");
    let d = start(&n, "plant_catch_up.toml", "free_running", &["--rate", "500"]);
    let mut z = zenoh(&n);
    let mut i = iox2(&n);
    let nsurf = z.info().surfaces.len();
    // Warm-up flood, not measured: the first messages of each kind fault in code pages of the
    // daemon and the client (a debug build idle for a while has them paged out) and open the
    // zenoh and iceoryx2 paths; the rate is about the steady flood.
    let warm = Instant::now();
    while warm.elapsed() < Duration::from_millis(750) {
        z.abuse(nsurf);
        i.abuse(nsurf);
    }
    std::thread::sleep(Duration::from_millis(400));
    let first = z.latest_state(TIMEOUT).expect("state");
    let b = z.status().expect("status").counters;
    let t0 = Instant::now();
    let mut rounds = 0u64;
    while t0.elapsed() < Duration::from_secs(3) {
        for c in [&mut z as &mut dyn Abuser, &mut i as &mut dyn Abuser] {
            c.abuse(nsurf);
        }
        rounds += 1;
    }
    // A control burst beyond the token bucket, back to back: rate limited however slowly the
    // host let the flood above run (a slow round stays under the sustained rate).
    for _ in 0..48 {
        let _ = z.control_raw(br#"{"op":"resume"}"#);
    }
    // Still answering controls once the flood is over (after the bucket refills).
    std::thread::sleep(Duration::from_millis(400));
    assert!(z.resume().expect("control").ok);
    let last = z.latest_state(TIMEOUT).expect("state");
    let a = z.status().expect("status").counters;
    let wall_s = (last.wall_time_ns - first.wall_time_ns) as f64 * 1e-9;
    let steps = last.step_index - first.step_index;
    let rate = steps as f64 / wall_s;
    eprintln!("{rounds} rounds of bad messages over {wall_s:.2} s: {steps} steps = {rate:.1} steps/s (500 Hz)");
    eprintln!("counters before {b:?}\ncounters after  {a:?}");
    assert!(rate > 0.7 * 500.0, "the plant slowed to {rate:.1} steps/s");
    let grew = |x: u64, y: u64, what: &str| assert!(y >= x + 2 * rounds.min(1), "{what}: {x} -> {y}");
    grew(b.rejected_decode, a.rejected_decode, "rejected_decode");
    grew(b.rejected_version, a.rejected_version, "rejected_version");
    grew(b.rejected_nonfinite, a.rejected_nonfinite, "rejected_nonfinite");
    grew(b.rejected_length, a.rejected_length, "rejected_length");
    grew(b.rejected_range, a.rejected_range, "rejected_range");
    grew(b.rejected_duplicate, a.rejected_duplicate, "rejected_duplicate");
    assert!(a.control_rate_limited > b.control_rate_limited, "control flood was rate limited");
    assert!(!last.has(flags::DIVERGED));
    drop((z, i));
    stop(d, libc::SIGTERM);
    crate::harness::remove_global_mgmt(&n.prefix);
}

/// One round of bad messages (decoded kinds go through the seq check first, so each uses a
/// fresh seq; the duplicate reuses an old one).
trait Abuser {
    fn abuse(&mut self, nsurf: usize);
}

impl<T: Transport> Abuser for PlantClient<T> {
    fn abuse(&mut self, nsurf: usize) {
        for m in [Malformed::Garbage, Malformed::Truncated, Malformed::Oversized, Malformed::WrongVersion] {
            self.transport().send_malformed(m).expect("send malformed");
        }
        let bad = [vec![f64::NAN; nsurf], vec![f64::INFINITY; nsurf], vec![0.0; nsurf + 3], vec![1.0; nsurf]];
        for d in bad {
            let seq = self.next_seq();
            let cmd = Command { step_index: 0, seq, t_send_ns: monotonic_ns(), deflections_rad: d };
            self.send_command(&cmd).expect("send");
        }
        // A good command, then its duplicate.
        let seq = self.next_seq();
        let cmd = Command { step_index: 0, seq, t_send_ns: monotonic_ns(), deflections_rad: vec![0.0; nsurf] };
        self.send_command(&cmd).expect("send");
        self.send_command(&cmd).expect("send duplicate");
        for _ in 0..5 {
            let _ = self.control_raw(br#"{"op":"resume"}"#);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Commands at 10× the plant rate (100 Hz plants, 1 kHz commands) on each transport for `AEROPLANT_LOAD_SECS` (default 60),
/// ten state subscribers on each transport, two plants (one commanded over zenoh, one over
/// iceoryx2). RSS of each plant is sampled every second: bounded growth after warm-up. Latest
/// wins: the applied seq never goes back and advances by ~10 per step (a FIFO would give 1),
/// nothing is counted as rejected, and the last command sent is the one applied in the end.
#[test]
fn load_ten_times_rate_ten_subscribers() {
    let _serial = serial();
    const RATE: f64 = 100.0;
    let secs = env_u64("AEROPLANT_LOAD_SECS", 60);
    let plants: Vec<(&str, Names)> =
        ["zenoh", "iceoryx2"].iter().map(|k| (*k, Names::new(&format!("rel_load_{k}")))).collect();
    let daemons: Vec<Proc> =
        plants.iter().map(|(_, n)| start(n, "plant.toml", "free_running", &["--rate", "100"])).collect();
    let stop_flag = Arc::new(AtomicBool::new(false));

    // Ten subscribers per transport per plant, each counting the states it receives.
    let mut subs = Vec::new();
    for (_, n) in &plants {
        for k in 0..20 {
            let (n, stop_flag) = (n.clone(), stop_flag.clone());
            let count = Arc::new(AtomicU64::new(0));
            let c2 = count.clone();
            let kind = if k < 10 { "zenoh" } else { "iceoryx2" };
            let h = std::thread::spawn(move || {
                let t: Box<dyn Transport> = if kind == "zenoh" {
                    Box::new(ZenohTransport::open(&n.plant_id, &ZenohOptions::client(&n.endpoint())).expect("zenoh"))
                } else {
                    Box::new(Iox2Transport::open(&n.plant_id, &iox2_opts(&n, true)).expect("iceoryx2 observer"))
                };
                let mut c = PlantClient::connect(t, TIMEOUT).expect("subscriber connect");
                let (mut first, mut last, mut got) = (None, 0u64, 0u64);
                while !stop_flag.load(Ordering::Relaxed) {
                    if let Some(s) = c.recv_state(Duration::from_millis(50)).expect("recv") {
                        if s.seq > last || first.is_none() {
                            first.get_or_insert(s.seq);
                            last = s.seq;
                            got += 1;
                        }
                    }
                }
                c2.store(got, Ordering::Relaxed);
                (first.unwrap_or(0), last)
            });
            subs.push((kind, count, h));
        }
    }

    // The commanding controllers: 2 kHz, deflection encodes the seq.
    let mut ctls = Vec::new();
    for (kind, n) in &plants {
        let (kind, n, stop_flag) = (kind.to_string(), n.clone(), stop_flag.clone());
        ctls.push(std::thread::spawn(move || {
            let mut c = boxed(&kind, &n);
            let period = Duration::from_secs_f64(1.0 / (10.0 * RATE));
            let mut next = Instant::now();
            let mut sent = 0u64;
            let mut applied: Vec<(u64, u64)> = Vec::new(); // (step, cmd_seq_applied)
            while !stop_flag.load(Ordering::Relaxed) {
                let seq = c.peek_seq();
                let d = 1e-4 * (seq % 1000) as f64;
                c.send(&[d, d, 0.0, 0.0, THROTTLE]).expect("send");
                sent += 1;
                while let Some(s) = c.recv_state(Duration::ZERO).expect("recv") {
                    applied.push((s.step_index, s.cmd_seq_applied));
                }
                next += period;
                if let Some(w) = next.checked_duration_since(Instant::now()) {
                    std::thread::sleep(w);
                }
            }
            // The last command is the one that ends up applied.
            let last = c.send(&[0.0, 0.0, 0.0, 0.0, THROTTLE]).expect("send last").seq;
            let s = c.wait_state(|s| s.cmd_seq_applied == last, TIMEOUT).expect("last command applied");
            applied.push((s.step_index, s.cmd_seq_applied));
            let st = c.status().expect("status");
            (kind, sent, applied, st)
        }));
    }

    let t0 = Instant::now();
    let mut rss: Vec<Vec<u64>> = vec![Vec::new(); daemons.len()];
    while t0.elapsed() < Duration::from_secs(secs) {
        std::thread::sleep(Duration::from_secs(1));
        for (j, d) in daemons.iter().enumerate() {
            rss[j].push(rss_kib(pid(d)));
        }
    }
    stop_flag.store(true, Ordering::Relaxed);
    let elapsed = t0.elapsed().as_secs_f64();
    for h in ctls {
        let (kind, sent, applied, st) = h.join().expect("controller thread");
        let c = &st.counters;
        let rejected = c.rejected_stale
            + c.rejected_duplicate
            + c.rejected_nonfinite
            + c.rejected_length
            + c.rejected_range
            + c.rejected_decode
            + c.rejected_version
            + c.rejected_future_step;
        assert!(applied.windows(2).all(|w| w[1].1 >= w[0].1), "{kind}: applied seq went back");
        let (f, l) = (applied[0], applied[applied.len() - 1]);
        let per_step = (l.1 - f.1) as f64 / (l.0 - f.0).max(1) as f64;
        eprintln!(
            "{kind}: {sent} commands in {elapsed:.1} s ({:.0}/s), {} steps, accepted {}, rejected {rejected}, \
             applied seq advances {per_step:.2} per step",
            sent as f64 / elapsed,
            st.step_index,
            c.commands_accepted
        );
        assert_eq!(rejected, 0, "{kind}: superseded commands are not rejections: {c:?}");
        // 10× is the target (the sender's speed is this machine's, not the plant's: a benchmark's
        // business). What the test needs is a real flood, several commands per step, so that
        // latest-wins is exercised; that holds on a loaded 2-core machine.
        assert!(sent >= 2 * st.step_index, "{kind}: only {sent} commands for {} steps", st.step_index);
        assert!(c.commands_accepted <= st.step_index + 1, "{kind}: at most one command applied per step");
        assert!(per_step > 1.5, "{kind}: latest wins (a FIFO would apply one per step): {per_step:.2}");
    }
    let mut worst: [f64; 2] = [1.0, 1.0];
    for (kind, count, h) in subs {
        let (first, last) = h.join().expect("subscriber thread");
        let got = count.load(Ordering::Relaxed);
        let published = last - first + 1;
        let share = got as f64 / published as f64;
        let w = &mut worst[usize::from(kind != "zenoh")];
        *w = w.min(share);
        assert!(share > 0.9, "{kind} subscriber got {got} of the {published} states published meanwhile");
    }
    eprintln!("subscribers: worst delivered share zenoh {:.4}, iceoryx2 {:.4}", worst[0], worst[1]);
    for (j, (kind, _)) in plants.iter().enumerate() {
        let r = &rss[j];
        // Warm-up: the forty client sessions connect and zenoh sizes its buffers during the first
        // seconds (2 s on a quiet machine, up to 8 s seen on a loaded one); a leak shows as growth
        // over the remaining three quarters of the run.
        let warm = r[(r.len() / 4).max(4).min(r.len() - 1)];
        let (max, end) = (*r.iter().max().unwrap(), *r.last().unwrap());
        eprintln!(
            "plant commanded over {kind}: RSS start {} KiB, after warm-up {warm} KiB, max {max} KiB, end {end} KiB",
            r[0]
        );
        eprintln!("  RSS series (KiB, 1 s apart): {r:?}");
        assert!(max <= warm + 4 * 1024, "{kind}: RSS grew from {warm} to {max} KiB under load");
    }
    for (d, (_, n)) in daemons.into_iter().zip(&plants) {
        stop(d, libc::SIGTERM);
        crate::harness::remove_global_mgmt(&n.prefix);
    }
}

/// `steps` lockstep steps over iceoryx2: every state's sim time is exactly step · dt, and the
/// plant's RSS at the end equals its RSS after the first 10 % (within 1 MiB).
fn soak(steps: u64) {
    let _serial = serial();
    let n = Names::new(&format!("rel_soak_{steps}"));
    let d = start(&n, "plant.toml", "lockstep", &[]);
    let p = pid(&d);
    let mut c = iox2(&n);
    let dt = c.info().dt_ns;
    let k0 = c.latest_state(TIMEOUT).expect("state").step_index;
    let u = [0.0, 0.0, 0.001, 0.001, THROTTLE];
    let t0 = Instant::now();
    let mut rss_start = 0;
    let mut rss_max = 0;
    for i in 1..=steps {
        let s = c.step(&u).unwrap_or_else(|e| panic!("step {i}: {e}"));
        assert_eq!(s.step_index, k0 + i);
        assert_eq!(s.sim_time_ns, s.step_index * dt, "sim time drifted at step {}", s.step_index);
        if i == steps / 10 {
            rss_start = rss_kib(p);
        }
        if i > steps / 10 && i % (steps / 20).max(1) == 0 {
            rss_max = rss_max.max(rss_kib(p));
        }
    }
    let rss_end = rss_kib(p);
    let wall = t0.elapsed().as_secs_f64();
    let st = c.wait_status(|s| s.step_index == k0 + steps).expect("status");
    eprintln!(
        "soak: {steps} lockstep steps over iceoryx2 in {wall:.1} s ({:.1} µs/step); sim time {} ns = {steps} × {dt} ns; \
         RSS at 10 % {rss_start} KiB, max {rss_max} KiB, end {rss_end} KiB",
        wall * 1e6 / steps as f64,
        st.step_index * dt
    );
    assert_eq!(st.counters.commands_accepted, k0 + steps);
    assert!(rss_end <= rss_start + 1024, "RSS grew from {rss_start} to {rss_end} KiB");
    drop(c);
    stop(d, libc::SIGTERM);
    crate::harness::remove_global_mgmt(&n.prefix);
}

#[test]
fn soak_lockstep_short() {
    soak(env_u64("AEROPLANT_SOAK_SHORT_STEPS", 20_000));
}

#[test]
#[ignore = "10^6 steps (~2 min): cargo test --test it reliability -- --ignored"]
fn soak_lockstep_million_steps() {
    soak(env_u64("AEROPLANT_SOAK_STEPS", 1_000_000));
}
