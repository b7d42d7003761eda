//! One conformance suite, run against both transports: an in-process daemon (lockstep, the
//! bundled male-uav model, zenoh on a per-test port and iceoryx2 with a per-test prefix) and a
//! [`PlantClient`] over [`ZenohTransport`] or [`Iox2Transport`]. The suite is generic over
//! [`Transport`]; every check asserts counts and values, none asserts timing.

use std::time::Duration;

use crate::harness::{fixture, Names, TIMEOUT};
use aeroplant::daemon::{Daemon, RunArgs};
use aeroplant_proto::client::{
    monotonic_ns, Iox2Options, Iox2Transport, Malformed, PlantClient, Transport, ZenohOptions, ZenohTransport,
};
use aeroplant_proto::{flags, Command, Status};

fn start(n: &Names) -> Daemon {
    let args = RunArgs {
        config: Some(fixture("plant.toml")),
        mode: Some("lockstep".into()),
        plant_id: Some(n.plant_id.clone()),
        zenoh_listen: vec![n.endpoint()],
        iox2_prefix: Some(n.prefix.clone()),
        status_hz: 20.0,
        control_timeout_ms: 3000,
        ..RunArgs::default()
    };
    Daemon::start(&args).expect("daemon starts")
}

fn zenoh_client(n: &Names) -> ZenohTransport {
    ZenohTransport::open(&n.plant_id, &ZenohOptions::client(&n.endpoint())).expect("zenoh client")
}

fn iox2_client(n: &Names) -> Iox2Transport {
    let o = Iox2Options { prefix: Some(n.prefix.clone()), ..Iox2Options::default() };
    Iox2Transport::open(&n.plant_id, &o).expect("iceoryx2 client")
}

fn zero(c: &PlantClient<impl Transport>) -> Vec<f64> {
    vec![0.0; c.info().surfaces.len()]
}

/// Info: names, units, rate, hash, protocol version.
fn info_roundtrip<T: Transport>(c: &mut PlantClient<T>, d: &Daemon) {
    let i = c.info().clone();
    assert_eq!(i.plant_id, d.info.plant_id);
    assert_eq!(i.protocol_version, aeroplant_proto::PROTOCOL_VERSION);
    assert_eq!(i.model_hash, d.info.model_hash);
    assert_eq!(i.dt_ns, 1_000_000);
    assert_eq!(i.rate_hz, 1000.0);
    assert_eq!(i.mode, aeroplant_proto::Mode::Lockstep);
    let surfaces: Vec<&str> = i.surfaces.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(surfaces, ["aileron_L", "aileron_R", "ruddervator_L", "ruddervator_R", "throttle"]);
    assert!(i.surfaces[..4].iter().all(|s| s.unit == "rad" && s.min_rad < 0.0 && s.max_rad > 0.0));
    let t = &i.surfaces[4];
    assert_eq!((t.unit.as_str(), t.min_rad, t.max_rad), ("1", 0.0, 1.0), "the engine's throttle, 0..1");
    // 8 rigid-body outputs, 6 modal coordinates and rates, 5 actual deflections (the throttle's
    // last), 9 outputs of each of the 4 sensors, 2 gust angles, 3 totals.
    assert_eq!(i.outputs.len(), 8 + 2 * 6 + 5 + 4 * 9 + 2 + 3);
    let names: Vec<&str> = i.outputs.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(&names[..8], &["u", "w", "q", "theta", "beta", "p", "r", "phi"]);
    assert_eq!(names[8], "eta_1");
    assert_eq!(names[14], "eta_dot_1");
    assert_eq!(names[20], "delta_aileron_L");
    assert_eq!(names[24], "delta_throttle");
    assert_eq!(i.outputs[24].unit, "1");
    assert_eq!(names[25], "imu_fx");
    assert_eq!(&names[61..], &["w_gust", "v_gust", "total_V_m_s", "total_alpha_rad", "total_theta_rad"]);
    assert_eq!(i.outputs[3].unit, "rad");
    assert_eq!(i.outputs[8].unit, "1");
    // A second query gives the same Info.
    let again = c.refresh_info().expect("info again").clone();
    assert_eq!(again, i);
}

/// Lockstep: the command for step k yields the state of step k+1, sim time = step · dt.
fn lockstep_steps<T: Transport>(c: &mut PlantClient<T>) {
    let dt = c.info().dt_ns;
    let s0 = c.latest_state(TIMEOUT).expect("a state");
    assert!(s0.has(flags::LOCKSTEP));
    let mut k = s0.step_index;
    for i in 0..20 {
        let mut u = zero(c);
        u[2] = 0.01 * (i % 3) as f64;
        u[3] = u[2];
        let seq = c.peek_seq();
        let s = c.step(&u).expect("step");
        assert_eq!(s.step_index, k + 1);
        assert_eq!(s.sim_time_ns, s.step_index * dt);
        assert_eq!(s.cmd_seq_applied, seq);
        assert!(s.has(flags::LOCKSTEP));
        assert_eq!(s.values.len(), c.info().outputs.len());
        assert!(s.values.iter().all(|v| v.is_finite()));
        k = s.step_index;
    }
}

/// Latest wins: while paused, three commands for the current step; on resume only the last is
/// applied and counted as accepted.
fn latest_wins<T: Transport>(c: &mut PlantClient<T>) {
    let k = c.latest_state(TIMEOUT).expect("state").step_index;
    let before = c.status().expect("status").counters;
    assert!(c.pause().expect("pause").ok);
    let p = c.wait_state(|s| s.has(flags::PAUSED), TIMEOUT).expect("paused state");
    assert_eq!(p.step_index, k);
    let u = zero(c);
    let seqs: Vec<u64> = (0..3).map(|_| c.send_for_step(k, &u).expect("send").seq).collect();
    assert!(c.resume().expect("resume").ok);
    let s = c.wait_state(|s| s.step_index == k + 1, TIMEOUT).expect("state k+1");
    assert_eq!(s.cmd_seq_applied, seqs[2], "the newest command wins");
    assert!(!s.has(flags::PAUSED));
    let after = c.wait_status(|st| st.step_index == k + 1).expect("status").counters;
    assert_eq!(after.commands_accepted, before.commands_accepted + 1);
    assert_eq!(after.rejected_duplicate, before.rejected_duplicate, "superseded commands are not rejections");
}

fn counters<T: Transport>(c: &mut PlantClient<T>) -> aeroplant_proto::Counters {
    c.status().expect("status").counters
}

fn wait_counter<T: Transport>(c: &mut PlantClient<T>, what: &str, f: impl Fn(&Status) -> bool) -> Status {
    c.wait_status(f).unwrap_or_else(|e| panic!("{}: counter {what} did not move: {e}", c.transport().name()))
}

/// Stale, duplicate, future-step, non-finite, wrong-length and out-of-range commands are
/// refused, counted, and do not advance the plant.
fn rejections<T: Transport>(c: &mut PlantClient<T>) {
    let s = c.step(&zero(c)).expect("step");
    let (k, applied) = (s.step_index, s.cmd_seq_applied);
    let n = zero(c).len();
    let cmd = |step: u64, seq: u64, d: Vec<f64>| Command {
        step_index: step,
        seq,
        t_send_ns: monotonic_ns(),
        deflections_rad: d,
    };
    let b = counters(c);

    c.send_command(&cmd(k, applied, vec![0.0; n])).expect("send");
    wait_counter(c, "rejected_duplicate", |s| s.counters.rejected_duplicate == b.rejected_duplicate + 1);
    c.send_command(&cmd(k, applied - 1, vec![0.0; n])).expect("send");
    wait_counter(c, "rejected_duplicate (older)", |s| s.counters.rejected_duplicate == b.rejected_duplicate + 2);
    let seq = c.next_seq();
    c.send_command(&cmd(k - 1, seq, vec![0.0; n])).expect("send");
    wait_counter(c, "rejected_stale", |s| s.counters.rejected_stale == b.rejected_stale + 1);
    let seq = c.next_seq();
    c.send_command(&cmd(k + 5, seq, vec![0.0; n])).expect("send");
    wait_counter(c, "rejected_future_step", |s| s.counters.rejected_future_step == b.rejected_future_step + 1);
    let seq = c.next_seq();
    c.send_command(&cmd(k, seq, vec![f64::NAN; n])).expect("send");
    wait_counter(c, "rejected_nonfinite", |s| s.counters.rejected_nonfinite == b.rejected_nonfinite + 1);
    let seq = c.next_seq();
    c.send_command(&cmd(k, seq, vec![0.0; n + 1])).expect("send");
    wait_counter(c, "rejected_length", |s| s.counters.rejected_length == b.rejected_length + 1);
    let seq = c.next_seq();
    c.send_command(&cmd(k, seq, vec![10.0; n])).expect("send");
    wait_counter(c, "rejected_range", |s| s.counters.rejected_range == b.rejected_range + 1);

    // None of them moved the plant: the next good command advances exactly one step.
    let seq = c.peek_seq();
    let s = c.step(&zero(c)).expect("step after rejections");
    assert_eq!(s.step_index, k + 1);
    assert_eq!(s.cmd_seq_applied, seq);
    let a = wait_counter(c, "after", |st| st.step_index == k + 1).counters;
    assert_eq!(a.commands_accepted, b.commands_accepted + 1);
    assert_eq!(a.rejected_duplicate, b.rejected_duplicate + 2);
    assert_eq!(a.rejected_stale, b.rejected_stale + 1);
    assert_eq!(a.rejected_future_step, b.rejected_future_step + 1);
    assert_eq!(a.rejected_nonfinite, b.rejected_nonfinite + 1);
    assert_eq!(a.rejected_length, b.rejected_length + 1);
    assert_eq!(a.rejected_range, b.rejected_range + 1);
}

/// Control: pause / resume / set_initial_condition / reset replies and effects.
fn controls<T: Transport>(c: &mut PlantClient<T>) {
    let theta = c.output("theta").expect("theta output");
    let dt = c.info().dt_ns;
    let b = counters(c);
    let r = c.set_initial_condition(&[("theta", 0.01), ("u", 1.5)]).expect("set ic");
    assert!(r.ok && r.reason.is_empty(), "{r:?}");
    let epoch = c.latest_state(TIMEOUT).expect("state").epoch;
    let s = c.reset_and_wait().expect("reset");
    assert_eq!(s.step_index, 0);
    assert_eq!(s.sim_time_ns, 0);
    assert_eq!(s.epoch, epoch + 1, "a reset starts a new epoch");
    assert!((s.values[theta] - 0.01).abs() < 1e-9, "theta after reset = {}", s.values[theta]);
    assert!((s.values[0] - 1.5).abs() < 1e-9, "u after reset = {}", s.values[0]);
    let s1 = c.step(&zero(c)).expect("step after reset");
    assert_eq!((s1.step_index, s1.sim_time_ns), (1, dt));

    let r = c.set_initial_condition(&[("no_such_output", 1.0)]).expect("set ic");
    assert!(!r.ok);
    assert!(r.reason.contains("no_such_output"), "{}", r.reason);
    let r = c.set_initial_condition(&[("delta_aileron_L", 5.0)]).expect("set ic");
    assert!(!r.ok && r.reason.contains("limits"), "{}", r.reason);
    // A refused IC leaves the stored one in place: the next reset applies theta = 0.01 again.
    let s = c.reset_and_wait().expect("reset");
    assert!((s.values[theta] - 0.01).abs() < 1e-9);
    assert!(c.set_initial_condition(&[]).expect("clear ic").ok);
    let s = c.reset_and_wait().expect("reset");
    assert!(s.values[theta].abs() < 1e-12);

    assert!(c.pause().expect("pause").ok);
    assert!(c.wait_state(|s| s.has(flags::PAUSED), TIMEOUT).is_ok());
    assert!(c.resume().expect("resume").ok);
    let s = c.step(&zero(c)).expect("step after resume");
    assert!(!s.has(flags::PAUSED));

    // {"op":"step"}: the plant advances that many steps holding the current command, each one
    // published, without a command.
    let k = s.step_index;
    let applied = s.cmd_seq_applied;
    let r = c.control_raw(br#"{"op":"step","steps":3}"#).expect("reply");
    assert!(r.ok, "{}", r.reason);
    let s3 = c.wait_state(|s| s.step_index == k + 3, TIMEOUT).expect("three steps");
    assert_eq!(s3.cmd_seq_applied, applied, "no command was applied");
    let r = c.control_raw(br#"{"op":"step"}"#).expect("reply");
    assert!(r.ok, "{}", r.reason);
    c.wait_state(|s| s.step_index == k + 4, TIMEOUT).expect("one more step (steps defaults to 1)");
    // ok: set_ic, reset, reset, clear ic, reset, pause, resume, step, step; refused: the two bad ICs.
    let a = wait_counter(c, "control_ok", |st| st.counters.control_ok >= b.control_ok + 9).counters;
    assert_eq!(a.control_ok, b.control_ok + 9);
    assert_eq!(a.control_refused, b.control_refused + 2);
}

/// Unknown or unsupported operations are refused with a reason.
fn refusals<T: Transport>(c: &mut PlantClient<T>) {
    let b = counters(c);
    let r = c.control_raw(br#"{"op":"fly_to_the_moon"}"#).expect("reply");
    assert!(!r.ok);
    assert!(r.reason.contains("fly_to_the_moon"), "{}", r.reason);
    let r = c.control_raw(b"{not json").expect("reply");
    assert!(!r.ok && !r.reason.is_empty());
    let r = c.control_raw(br#"{"op":"step","steps":0}"#).expect("reply");
    assert!(!r.ok && r.reason.contains("steps must be 1 to"), "{}", r.reason);
    let a = wait_counter(c, "control_refused", |s| s.counters.control_refused == b.control_refused + 3).counters;
    assert_eq!(a.control_ok, b.control_ok);
}

/// Transport-level rejections (wrong protocol version, garbage) are counted in the Status.
fn status_counters<T: Transport>(c: &mut PlantClient<T>) {
    let b = counters(c);
    c.transport().send_malformed(Malformed::WrongVersion).expect("send");
    wait_counter(c, "rejected_version", |s| s.counters.rejected_version == b.rejected_version + 1);
    c.transport().send_malformed(Malformed::Garbage).expect("send");
    let s = wait_counter(c, "rejected_decode", |s| s.counters.rejected_decode == b.rejected_decode + 1);
    assert_eq!(s.counters.commands_accepted, b.commands_accepted);
    assert_eq!(s.plant_id, c.info().plant_id);
    assert_eq!(s.mode, aeroplant_proto::Mode::Lockstep);
    // And the plant still steps.
    let k = c.latest_state(TIMEOUT).expect("state").step_index;
    assert_eq!(c.step(&zero(c)).expect("step").step_index, k + 1);
}

/// Truncated and oversized payloads are decode rejections; the plant still steps exactly once
/// per good command afterwards.
fn malformed_payloads<T: Transport>(c: &mut PlantClient<T>) {
    let b = counters(c);
    c.transport().send_malformed(Malformed::Truncated).expect("send");
    wait_counter(c, "rejected_decode (truncated)", |s| s.counters.rejected_decode == b.rejected_decode + 1);
    c.transport().send_malformed(Malformed::Oversized).expect("send");
    let s = wait_counter(c, "rejected_decode (oversized)", |s| s.counters.rejected_decode == b.rejected_decode + 2);
    assert_eq!(s.counters.commands_accepted, b.commands_accepted);
    let k = c.latest_state(TIMEOUT).expect("state").step_index;
    assert_eq!(c.step(&zero(c)).expect("step").step_index, k + 1);
}

/// Command flood: 1000 commands for the current step while paused, then resume: exactly one
/// step, the newest command applied, none of the superseded ones counted as a rejection. Then
/// 1000 commands for a past step while running: refused as stale (each one counted once at
/// most), the plant steps exactly once per good command in between and after.
fn command_flood<T: Transport>(c: &mut PlantClient<T>) {
    const N: usize = 1000;
    let k = c.latest_state(TIMEOUT).expect("state").step_index;
    let b = counters(c);
    assert!(c.pause().expect("pause").ok);
    c.wait_state(|s| s.has(flags::PAUSED), TIMEOUT).expect("paused");
    let u = zero(c);
    let mut last = 0;
    for i in 0..N {
        let mut d = u.clone();
        d[0] = 1e-4 * (i % 100) as f64;
        last = c.send_for_step(k, &d).expect("send").seq;
    }
    assert!(c.resume().expect("resume").ok);
    let s = c.wait_state(|s| s.step_index == k + 1, TIMEOUT).expect("state k+1");
    assert_eq!(s.cmd_seq_applied, last, "latest wins after a flood");
    let a = c.wait_status(|st| st.step_index == k + 1).expect("status").counters;
    assert_eq!(a.commands_accepted, b.commands_accepted + 1);
    assert_eq!((a.rejected_duplicate, a.rejected_stale), (b.rejected_duplicate, b.rejected_stale));

    // Stale flood while running, interleaved with real steps.
    let mut k = k + 1;
    for round in 0..4 {
        for _ in 0..N / 4 {
            let seq = c.next_seq();
            let cmd = Command { step_index: k - 1, seq, t_send_ns: monotonic_ns(), deflections_rad: u.clone() };
            c.send_command(&cmd).expect("send stale");
        }
        let s = c.step(&u).unwrap_or_else(|e| panic!("step in flood round {round}: {e}"));
        assert_eq!(s.step_index, k + 1, "one step per good command during a flood");
        k += 1;
    }
    let a2 = c.wait_status(|st| st.step_index == k).expect("status").counters;
    let stale = a2.rejected_stale - a.rejected_stale;
    assert!(stale >= 1 && stale <= N as u64, "stale rejections {stale} of {N}");
    assert_eq!(a2.commands_accepted, a.commands_accepted + 4);
}

/// Control flood: 300 requests back to back. The first burst is served, the rest refused as
/// rate limited and counted; stepping is unaffected; after the bucket refills a request is
/// served again.
fn control_flood<T: Transport>(c: &mut PlantClient<T>) {
    const N: u64 = 300;
    let b = counters(c);
    let (mut ok, mut limited) = (0u64, 0u64);
    for _ in 0..N {
        let r = c.control_raw(br#"{"op":"resume"}"#).expect("reply");
        if r.ok {
            ok += 1;
        } else {
            assert!(r.reason.starts_with("rate limited"), "{}", r.reason);
            limited += 1;
        }
    }
    assert!(limited > 0 && ok >= 1, "ok {ok}, limited {limited}");
    let k = c.latest_state(TIMEOUT).expect("state").step_index;
    assert_eq!(c.step(&zero(c)).expect("step during the flood's aftermath").step_index, k + 1);
    let seen = std::cell::Cell::new((0, 0, 0));
    let a = c
        .wait_status(|s| {
            seen.set((s.counters.control_ok, s.counters.control_refused, s.counters.control_rate_limited));
            s.counters.control_rate_limited == b.control_rate_limited + limited
        })
        .unwrap_or_else(|e| {
            panic!(
                "{}: control_rate_limited: {e}; client saw ok {ok} limited {limited}, plant (ok, refused, limited) \
                 went from {:?} to {:?}",
                c.transport().name(),
                (b.control_ok, b.control_refused, b.control_rate_limited),
                seen.get()
            )
        })
        .counters;
    assert_eq!(a.control_ok, b.control_ok + ok);
    assert_eq!(a.control_refused, b.control_refused + limited);
    std::thread::sleep(Duration::from_millis(400)); // > CONTROL_BURST / CONTROL_RATE_HZ
    assert!(c.control_raw(br#"{"op":"resume"}"#).expect("reply").ok, "served again after the refill");
}

fn suite<T: Transport>(t: T, d: &Daemon) {
    let mut c = PlantClient::connect(t, TIMEOUT).expect("connect");
    info_roundtrip(&mut c, d);
    lockstep_steps(&mut c);
    latest_wins(&mut c);
    rejections(&mut c);
    controls(&mut c);
    refusals(&mut c);
    status_counters(&mut c);
    malformed_payloads(&mut c);
    command_flood(&mut c);
    control_flood(&mut c);
}

#[test]
fn conformance_zenoh() {
    let n = Names::new("conformance_zenoh");
    let d = start(&n);
    suite(zenoh_client(&n), &d);
    let rep = d.stop().expect("stop");
    assert!(rep.zenoh_closed);
    crate::harness::remove_global_mgmt(&n.prefix);
}

#[test]
fn conformance_iceoryx2() {
    let n = Names::new("conformance_iceoryx2");
    let d = start(&n);
    suite(iox2_client(&n), &d);
    d.stop().expect("stop");
    assert!(crate::harness::iox2_leftovers(&n.prefix).is_empty(), "{:?}", crate::harness::iox2_leftovers(&n.prefix));
    crate::harness::remove_global_mgmt(&n.prefix);
}

/// Both transports at once against one plant: a zenoh and an iceoryx2 controller see the same
/// steps (states fan out), and either one can step.
#[test]
fn conformance_both_transports_share_one_plant() {
    let n = Names::new("conformance_both");
    let d = start(&n);
    let mut z = PlantClient::connect(zenoh_client(&n), TIMEOUT).expect("zenoh");
    let mut i = PlantClient::connect(iox2_client(&n), TIMEOUT).expect("iceoryx2");
    let u = vec![0.0, 0.0, 0.0, 0.0, 0.5];
    let s = z.step(&u).expect("zenoh step");
    let seen = i.wait_state(|x| x.step_index == s.step_index, TIMEOUT).expect("iceoryx2 sees it");
    assert_eq!(seen.seq, s.seq);
    assert_eq!(seen.values, s.values);
    // The iceoryx2 controller continues the seq numbering from cmd_seq_applied.
    assert!(i.peek_seq() > s.cmd_seq_applied);
    let s2 = i.step(&u).expect("iceoryx2 step");
    assert_eq!(s2.step_index, s.step_index + 1);
    let seen = z.wait_state(|x| x.step_index == s2.step_index, TIMEOUT).expect("zenoh sees it");
    assert_eq!(seen.cmd_seq_applied, s2.cmd_seq_applied);
    drop((z, i));
    let _ = d.stop();
    std::thread::sleep(Duration::from_millis(10));
    crate::harness::remove_global_mgmt(&n.prefix);
}
