//! The autopilot bridges against mock autopilots (tools/python/mock_px4.py, written with
//! pymavlink from the MAVLink definitions; tools/python/mock_ardupilot.py, from ArduPilot's JSON
//! backend description) and a lockstep daemon flying through moderate turbulence: the lockstep
//! clocks advance by exactly one autopilot step per message for a minute of flight, the mocks'
//! attitude hold keeps the aircraft level, bad packets are dropped and counted, a killed
//! autopilot stops the plant's stepping with its state kept; and the kinematics the ArduPilot
//! backend reports integrate: the position is the integral of the velocity.

use std::net::UdpSocket;
use std::process::Command;
use std::time::Duration;

use crate::harness::{daemon, daemon_args, fixture, free_port, iox2_client, python, root, stop_daemon, Names, Proc};
use serde_json::Value;

/// One minute of flight at the autopilots' 250 Hz.
const SECONDS: f64 = 60.0;
const STEPS: u64 = 15_000;
/// Attitude bounds of the mocks' PD hold in moderate turbulence (MIL-F-8785C at 300 m, seeded),
/// rad: about 1.5° of bank and of pitch error (measured: see the test output).
const ROLL_BOUND_RAD: f64 = 0.026;
const PITCH_BOUND_RAD: f64 = 0.026;
/// Mean airspeed error over the last 10 s of a 2 m/s speed step flown on the throttle, m/s
/// (the mocks' PI speed hold, time constant about 7 s, in moderate turbulence).
const SPEED_BOUND_M_S: f64 = 0.5;
/// The bundled case's trim pitch attitude (2°): the mocks' pitch reference.
const THETA0: &str = "0.03490658503988659";

/// A lockstep daemon, through seeded moderate turbulence if `turbulence`.
fn plant(n: &Names, turbulence: bool) -> (Proc, std::path::PathBuf) {
    let cfg = std::env::temp_dir().join(format!("{}-plant.toml", n.plant_id));
    let mut text = std::fs::read_to_string(fixture("plant.toml")).unwrap();
    if turbulence {
        text += "\n[turbulence]\nmodel = \"dryden\"\nlevel = \"moderate\"\naltitude_m = 300\nseed = 21\n";
    }
    std::fs::write(&cfg, text).unwrap();
    let mut args = daemon_args(n, "lockstep");
    args[1] = cfg.to_str().unwrap().to_string();
    let mut d = daemon(&n.plant_id, &args, Duration::from_secs(900));
    d.wait_line("aeroplant: ready", Duration::from_secs(300));
    (d, cfg)
}

fn bridge(which: &str, n: &Names, port: u16, extra: &[&str]) -> Proc {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_aeroplant"));
    cmd.args([which, "--plant-id", &n.plant_id, "--transport", "iceoryx2", "--iox2-prefix", &n.prefix])
        .args(["--port", &port.to_string(), "--idle-timeout-s", "60"])
        .args(extra);
    let mut p = Proc::spawn(which, cmd, Duration::from_secs(600));
    p.wait_line(&format!("aeroplant {which}: ready"), Duration::from_secs(60));
    p
}

fn mock(script: &str, port: u16, extra: &[&str]) -> Value {
    let mut cmd = Command::new(python());
    cmd.arg(root().join("tools/python").join(script)).args(["--port", &port.to_string()]).args(extra);
    let mut p = Proc::spawn(script, cmd, Duration::from_secs(600));
    let (code, out, err) = p.wait_exit(Duration::from_secs(600));
    let line = out.lines().last().unwrap_or_default();
    let v: Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{script}: not JSON ({e}): {out}\n{err}"));
    assert!(code == Some(0) || v["stopped"] == "exit_after", "{script} exit {code:?}: {v}\n{err}");
    v
}

/// The bridge's last stdout line (its summary), after it exited by itself.
fn summary(mut p: Proc) -> String {
    let (code, out, err) = p.wait_exit(Duration::from_secs(60));
    assert_eq!(code, Some(0), "bridge\nstdout:\n{out}\nstderr:\n{err}");
    out.lines().last().unwrap_or_default().to_string()
}

/// The plant's step index now and after `wait`: lockstep with nobody stepping stays put.
fn plant_is_held(n: &Names) -> (u64, u64) {
    let mut c = iox2_client(n);
    let a = c.latest_state(Duration::from_secs(5)).expect("state").step_index;
    std::thread::sleep(Duration::from_millis(500));
    let b = c.latest_state(Duration::from_secs(5)).expect("state").step_index;
    (a, b)
}

#[test]
fn px4_mock_flies_a_minute_in_lockstep_and_a_killed_px4_stops_the_plant() {
    let n = Names::new("sitl_px4");
    // The venv first: a bridge waits for its autopilot only --idle-timeout-s, and making the venv
    // on a fresh clone (or waiting for another test that makes it) can take longer.
    let _ = python();
    let (d, cfg) = plant(&n, true);
    let port = free_port(n.port + 1);
    let b = bridge("px4", &n, port, &["--duration-s", &SECONDS.to_string(), "--seed", "3"]);
    let v = mock("mock_px4.py", port, &["--duration-s", &SECONDS.to_string(), "--theta-ref", THETA0]);
    let line = summary(b);
    eprintln!("mock PX4: {v}\nbridge: {line}");
    assert_eq!(v["ok"], true, "{v}");
    assert_eq!(v["hil_sensor"], STEPS);
    assert_eq!(v["time_usec_diffs"], serde_json::json!([4000]), "every HIL_SENSOR one step after the last");
    assert_eq!((v["time_repeated"].as_bool(), v["time_went_back"].as_bool()), (Some(false), Some(false)));
    assert_eq!(v["hil_gps"], STEPS / 25);
    assert_eq!(v["decode_errors"], 0);
    let (roll, pitch) = (v["max_abs_roll"].as_f64().unwrap(), v["max_abs_pitch_err"].as_f64().unwrap());
    assert!(roll > 1e-4, "the turbulence moves the aircraft ({roll})");
    assert!(roll < ROLL_BOUND_RAD && pitch < PITCH_BOUND_RAD, "attitude held: |φ| ≤ {roll}, |Δθ| ≤ {pitch}");
    assert!(line.contains(&format!("{STEPS} steps")), "{line}");
    assert!(line.contains("dropped: 0 bad checksums, 0 unknown messages"), "{line}");
    assert!(line.contains("0 duplicate actuator messages, 0 non-finite controls"), "{line}");
    // The speed hold on PX4's motor output keeps the trim speed.
    let tail = v["mean_speed_err_tail"].as_f64().unwrap();
    assert!(tail.abs() < SPEED_BOUND_M_S, "airspeed over the last 10 s: mean error {tail} m/s");

    // Killed half way through a second flight that starts with bad input (before each of the
    // first 3 answers: garbage, a bad checksum, an unknown id, a MAVLink 1 frame, a duplicate,
    // then a NaN control): dropped and counted, the plant unharmed; the bridge stops at the
    // kill, the plant holds its state.
    let b = bridge("px4", &n, port, &["--keep-state"]);
    let v = mock(
        "mock_px4.py",
        port,
        &["--duration-s", "10", "--exit-after-s", "2", "--theta-ref", THETA0, "--bad-frames", "3"],
    );
    let line = summary(b);
    eprintln!("killed mock PX4: {v}\nbridge: {line}");
    assert_eq!(v["bad_frames_sent"], 3);
    let count = |what: &str| -> u64 {
        let head = line.split(&format!(" {what}")).next().unwrap_or_default();
        head.rsplit(' ').next().and_then(|x| x.parse().ok()).unwrap_or_else(|| panic!("'{what}' in {line}"))
    };
    assert_eq!(count("bad checksums"), 3, "{line}");
    assert_eq!(count("unknown messages"), 3, "{line}");
    assert_eq!(count("MAVLink 1 frames"), 3, "{line}");
    assert!(count("garbage bytes") >= 3 * 25, "{line}");
    assert_eq!(count("duplicate actuator messages"), 3, "{line}");
    assert_eq!(count("non-finite controls"), 3, "{line}");
    assert!(v["max_abs_roll"].as_f64().unwrap() < ROLL_BOUND_RAD, "the plant unharmed: {v}");
    assert!(line.contains("PX4 closed the connection") || line.contains("PX4 reset the connection"), "{line}");
    let second: u64 = line.split(" steps (").next().and_then(|s| s.rsplit(' ').next()).unwrap().parse().unwrap();
    assert!((499..=501).contains(&second), "the second flight ended at the kill, 2 s in ({second} steps)");
    let (a, after) = plant_is_held(&n);
    assert_eq!(a, after, "nobody steps a lockstep plant");
    assert_eq!(a, 4 * (STEPS + second), "the plant is where the two flights left it");
    let _ = stop_daemon(d, libc::SIGINT);
    crate::harness::remove_global_mgmt(&n.prefix);
    let _ = std::fs::remove_file(cfg);
}

#[test]
fn ardupilot_mock_flies_a_minute_in_lockstep_and_bad_packets_are_dropped() {
    let n = Names::new("sitl_ardupilot");
    // The venv first: a bridge waits for its autopilot only --idle-timeout-s, and making the venv
    // on a fresh clone (or waiting for another test that makes it) can take longer.
    let _ = python();
    let (d, cfg) = plant(&n, true);
    let port = free_port(n.port + 1);
    let b = bridge("ardupilot", &n, port, &["--duration-s", &SECONDS.to_string()]);
    let v = mock(
        "mock_ardupilot.py",
        port,
        &["--duration-s", &SECONDS.to_string(), "--bad-packets", "6", "--theta-ref", THETA0, "--v-ref-offset", "2"],
    );
    let line = summary(b);
    eprintln!("mock ArduPilot: {v}\nbridge: {line}");
    assert_eq!(v["ok"], true, "{v}");
    assert_eq!(v["timestamp_errors"], 0);
    assert_eq!(v["replies"], STEPS + 1, "the start state, then one per frame");
    assert_eq!((v["time_repeated"].as_bool(), v["time_went_back"].as_bool()), (Some(false), Some(false)));
    let (roll, pitch) = (v["max_abs_roll"].as_f64().unwrap(), v["max_abs_pitch_err"].as_f64().unwrap());
    assert!(roll > 1e-4, "the turbulence moves the aircraft ({roll})");
    assert!(roll < ROLL_BOUND_RAD && pitch < PITCH_BOUND_RAD, "attitude held: |φ| ≤ {roll}, |Δθ| ≤ {pitch}");
    assert!(line.contains(&format!("{STEPS} steps")), "{line}");
    assert!(line.contains("dropped: 6 of the wrong size or magic, 0 of another frame rate"), "{line}");
    // The mock's speed hold flies a 2 m/s speed step on the throttle (SERVO5 → the engine).
    let tail = v["mean_speed_err_tail"].as_f64().unwrap();
    let (v_ref, thr) = (v["v_ref"].as_f64().unwrap(), v["throttle_last"].as_f64().unwrap());
    assert!((v_ref - 52.0).abs() < 1e-6, "the reference: the trim speed + 2 m/s ({v_ref})");
    assert!(tail.abs() < SPEED_BOUND_M_S, "airspeed over the last 10 s: mean error {tail} m/s");
    assert!(thr > 0.479 + 0.01, "more throttle than the trim's for 2 m/s more ({thr})");
    let _ = stop_daemon(d, libc::SIGINT);
    crate::harness::remove_global_mgmt(&n.prefix);
    let _ = std::fs::remove_file(cfg);
}

/// This test is ArduPilot (250 Hz; neutral PWM, and an aileron and elevator doublet from 1 s
/// to 3 s) on a calm plant and reads the JSON states: the accelerometer in trim reads
/// g (sin θ0, 0, −cos θ0); over 20 s the position is the integral
/// of the reported velocity to the trapezoid rule's error (the bridge integrates exactly over
/// each plant step with the velocity held; the reported velocity is sampled every 4 plant
/// steps), and the attitude stays a unit quaternion.
#[test]
fn the_ardupilot_backend_reports_consistent_kinematics() {
    let n = Names::new("sitl_kinematics");
    let (d, cfg) = plant(&n, false);
    let port = free_port(n.port + 1);
    let b = bridge("ardupilot", &n, port, &["--duration-s", "20"]);
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut pkt = [0u8; 40];
    pkt[0..2].copy_from_slice(&18458u16.to_le_bytes());
    pkt[2..4].copy_from_slice(&250u16.to_le_bytes());
    for k in 0..16 {
        pkt[8 + 2 * k..10 + 2 * k].copy_from_slice(&1500u16.to_le_bytes());
    }
    let mut states: Vec<Value> = Vec::new();
    let mut buf = [0u8; 2048];
    for frame in 0u32..=5000 {
        pkt[4..8].copy_from_slice(&frame.to_le_bytes());
        let pwm: u16 = match frame {
            250..500 => 1600,
            500..750 => 1400,
            _ => 1500,
        };
        for k in 0..4 {
            pkt[8 + 2 * k..10 + 2 * k].copy_from_slice(&pwm.to_le_bytes());
        }
        sock.send_to(&pkt, ("127.0.0.1", port)).unwrap();
        let (len, _) = sock.recv_from(&mut buf).expect("a reply");
        let text = std::str::from_utf8(&buf[..len]).unwrap();
        assert!(text.starts_with('\n') && text.ends_with('\n'), "framed by newlines");
        states.push(serde_json::from_str(text.trim()).unwrap());
    }
    let line = summary(b);
    eprintln!("bridge: {line}");
    let v3 = |s: &Value, k: &str| -> [f64; 3] { [0, 1, 2].map(|i| s[k][i].as_f64().unwrap()) };
    let acc0 = [0, 1, 2].map(|i| states[0]["imu"]["accel_body"][i].as_f64().unwrap());
    let theta0 = 0.034_906_585_039_886_59_f64; // the bundled case's trim (2°)
    let g = 9.80665;
    for (a, b) in acc0.iter().zip([g * theta0.sin(), 0.0, -g * theta0.cos()]) {
        assert!((a - b).abs() < 1e-9, "accelerometer in trim: {acc0:?}");
    }
    let dt = 1.0 / 250.0;
    let mut integral = v3(&states[0], "position");
    let (mut worst, mut dv_sum) = (0.0f64, 0.0f64);
    for w in states.windows(2) {
        let (v0, v1) = (v3(&w[0], "velocity"), v3(&w[1], "velocity"));
        for i in 0..3 {
            integral[i] += 0.5 * dt * (v0[i] + v1[i]);
        }
        dv_sum += (0..3).map(|i| (v1[i] - v0[i]).abs()).sum::<f64>();
        let p = v3(&w[1], "position");
        worst = worst.max((0..3).map(|i| (p[i] - integral[i]).abs()).fold(0.0, f64::max));
        let q: f64 = (0..4).map(|i| w[1]["quaternion"][i].as_f64().unwrap().powi(2)).sum();
        assert!((q - 1.0).abs() < 1e-12, "unit quaternion");
    }
    let north = v3(states.last().unwrap(), "position")[0];
    // The velocity held over each of the 4 plant steps of a frame instead of varying linearly:
    // at most half a frame's velocity change times the frame, summed.
    let bound = dv_sum * dt * 0.5 + 1e-9 * north.abs();
    eprintln!("position vs ∫velocity: worst {worst:.3e} m over {north:.1} m north (bound {bound:.3e} m)");
    assert!(north > 0.9 * 50.0 * 20.0, "flew north at about the trim speed: {north} m");
    assert!(dv_sum > 1.0, "the doublet moved the aircraft (Σ|Δv| = {dv_sum} m/s)");
    assert!(worst <= bound, "position vs the integral of the velocity: {worst} m > {bound} m");
    let _ = stop_daemon(d, libc::SIGINT);
    crate::harness::remove_global_mgmt(&n.prefix);
    let _ = std::fs::remove_file(cfg);
}
