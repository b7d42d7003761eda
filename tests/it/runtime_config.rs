//! plant.toml parsing and validation: the valid fixture, the shipped example, and invalid
//! fixtures whose messages must name the file and the key.

use std::path::{Path, PathBuf};

use aeroplant::config::{load_config, parse_config, parse_config_with, Overrides};
use aeroplant::config::{BuildError, ZenohMode, DEFAULT_MLOCKALL, DEFAULT_SCHED_FIFO};
use aeroplant::plant::synthetic::synthetic_aircraft;
use aeroplant::plant::ActuatorDynamics;
use aeroplant::runtime::{Mode, OverrunPolicy, WaitParams, WaitStrategy, WatchdogPolicy};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/plant").join(name)
}

#[test]
fn valid_fixture_parses_into_typed_settings() {
    let c = load_config(&fixture("valid.toml")).unwrap();
    let dir = fixture("");
    assert_eq!(c.source, "valid.toml");
    assert_eq!(c.plant_id, "hil_rig_2");
    assert_eq!(c.model.as_deref(), Some(dir.join("models/aero.json").as_path()));
    assert_eq!(c.rate_hz, 2000.0);
    assert_eq!(c.dt_s(), 5e-4);
    assert_eq!(c.mode, Mode::Lockstep);
    assert_eq!(c.overrun_policy, OverrunPolicy::CatchUp);
    assert!(c.allow_unstable);
    assert_eq!(c.state_decimation, 4);
    assert!(c.realtime.sched_fifo && c.realtime.mlockall);
    assert_eq!((c.realtime.priority, c.realtime.cpu), (70, Some(1)));
    assert_eq!(c.watchdog.timeout_ns, 50_000_000);
    assert_eq!(c.watchdog.policy, WatchdogPolicy::Zero);
    assert_eq!(c.max_state_norm, 1e4);
    assert_eq!(c.recording.csv.as_deref(), Some(dir.join("out/run.csv").as_path()));
    assert_eq!(c.recording.mcap.as_deref(), Some(Path::new("/tmp/run.mcap")));
    assert_eq!(c.recording.ring_rows, 1000);
    assert!(c.transports.zenoh.enabled && c.transports.iceoryx2_enabled);
    assert_eq!(c.transports.zenoh.mode, ZenohMode::Client);
    assert_eq!(c.transports.zenoh.connect, vec!["tcp/127.0.0.1:7447".to_string()]);

    // Actuators: default, and the merge of overrides over it.
    let d = c.actuators.default;
    assert_eq!(d.dynamics, ActuatorDynamics::third_order_butterworth(25.0));
    assert_eq!((d.limits.min, d.limits.max, d.limits.rate), (-0.3, 0.3, 1.5));
    let ail = c.actuators.per_surface["aileron_L"];
    assert_eq!(ail.dynamics, ActuatorDynamics::third_order_butterworth(30.0));
    assert_eq!((ail.trim, ail.limits.rate), (0.02, 1.5));
    let rud = c.actuators.per_surface["rudder"];
    assert_eq!(rud.dynamics, ActuatorDynamics::second_order(40.0, 0.6));
    let ele = c.actuators.per_surface["elevator"];
    assert_eq!(ele.dynamics, ActuatorDynamics::ThirdOrder { a0: 27000.0, a1: 1800.0, a2: 60.0 });
    assert_eq!((ele.limits.min, ele.limits.max), (-0.4, 0.3));

    let rs = c.runtime_settings();
    assert_eq!((rs.mode, rs.state_decimation), (Mode::Lockstep, 4));
    let po = c.plant_options();
    assert!(po.allow_unstable && po.dt_s == 5e-4);
}

#[test]
fn shipped_example_config_is_valid_and_builds_a_plant() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/plant.toml");
    let c = load_config(&path).unwrap();
    assert_eq!(c.mode, Mode::FreeRunning);
    assert_eq!(c.rate_hz, 1000.0);
    assert_eq!(c.wait, WaitStrategy::default(), "the example shows the defaults");
    // The real-time defaults: SCHED_FIFO on (best effort), mlockall opt-in; the example shows them.
    let dir = std::env::temp_dir().join(format!("aeroplant-it-minimal-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let minimal = dir.join("plant.toml");
    std::fs::write(&minimal, "rate_hz = 500.0\n").unwrap();
    let m = load_config(&minimal).unwrap();
    assert!(m.realtime.sched_fifo && !m.realtime.mlockall && m.realtime.priority == 80);
    assert_eq!((m.realtime.sched_fifo, m.realtime.mlockall), (DEFAULT_SCHED_FIFO, DEFAULT_MLOCKALL));
    assert_eq!(c.realtime, m.realtime, "the example shows the real-time defaults");
    std::fs::remove_dir_all(&dir).unwrap();
    let syn = synthetic_aircraft(2, 1, &["elevator", "aileron"], 1);
    let p = c.build_plant(&syn.model).unwrap();
    assert_eq!(p.dt_s(), 1e-3);
    assert_eq!(p.n_inputs(), 2);
}

#[test]
fn override_for_an_unknown_surface_names_the_section() {
    let c = load_config(&fixture("valid.toml")).unwrap();
    let syn = synthetic_aircraft(1, 0, &["elevator", "rudder"], 1);
    let e = c.build_plant(&syn.model).unwrap_err();
    assert!(matches!(e, BuildError::Config(_)));
    let m = e.to_string();
    assert!(m.starts_with("valid.toml: [actuators.aileron_L]"), "{m}");
    assert!(m.contains("no surface 'aileron_L'"), "{m}");
}

/// (fixture, substrings the message must contain)
const INVALID: &[(&str, &[&str])] = &[
    ("invalid_bandwidth.toml", &["invalid_bandwidth.toml: [actuators.aileron_L] bandwidth_rad_s: must be > 0, got -3"]),
    ("invalid_unknown_key.toml", &["invalid_unknown_key.toml", "polcy", "unknown field"]),
    ("invalid_mode.toml", &["invalid_mode.toml: mode: expected one of free_running | lockstep | batch, got \"fast\""]),
    ("invalid_rate.toml", &["invalid_rate.toml: rate_hz: must be > 0, got 0"]),
    ("invalid_limits.toml", &["invalid_limits.toml: [actuators.default] max_rad: must be > min_rad"]),
    ("invalid_hurwitz.toml", &["invalid_hurwitz.toml: [actuators.flap] a0/a1/a2:", "Routh"]),
    ("invalid_watchdog_policy.toml", &["invalid_watchdog_policy.toml: [watchdog] policy:", "\"panic\""]),
    ("invalid_priority.toml", &["invalid_priority.toml: [realtime] priority: must be in 1..=99, got 150"]),
    ("invalid_order.toml", &["invalid_order.toml: [actuators.spoiler] order: must be 2 or 3, got 4"]),
    ("invalid_decimation.toml", &["invalid_decimation.toml: state_decimation: must be ≥ 1, got 0"]),
    ("invalid_zenoh_endpoint.toml", &["invalid_zenoh_endpoint.toml: [transports.zenoh] listen:", "127.0.0.1:7447"]),
    ("invalid_type.toml", &["invalid_type.toml", "rate_hz"]),
    ("invalid_missing_rate.toml", &["invalid_missing_rate.toml: rate_hz: missing"]),
    ("invalid_zeta_order3.toml", &["invalid_zeta_order3.toml: [actuators.default] zeta: only for order = 2"]),
];

#[test]
fn invalid_fixtures_name_the_file_and_the_key() {
    for (name, needles) in INVALID {
        let e = load_config(&fixture(name)).expect_err(name);
        let m = e.to_string();
        for n in *needles {
            assert!(m.contains(n), "{name}: message {m:?} lacks {n:?}");
        }
    }
    // Every invalid fixture on disk is covered above.
    let on_disk = std::fs::read_dir(fixture(""))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("invalid_"));
    assert_eq!(on_disk.count(), INVALID.len());
}

#[test]
fn more_validation_cases_inline() {
    let base = Path::new("/cfg");
    let err = |t: &str| parse_config(t, "plant.toml", base).unwrap_err().to_string();
    assert!(err("rate_hz = 1e9").contains("rate_hz: must be ≤ 1e6"));
    assert!(err("rate_hz = 10\nplant_id = \"a/b\"").contains("plant.toml: plant_id:"));
    assert!(err("rate_hz = 10\n[actuators.x]\na0 = 1.0").contains("[actuators.x] a1: missing"));
    assert!(err("rate_hz = 10\n[actuators.x]\norder = 2\na0 = 1.0").contains("[actuators.x] a0: only for order = 3"));
    assert!(err("rate_hz = 10\n[actuators.x]\ntrim_rad = 0.5").contains("[actuators.x] trim_rad: must lie within"));
    assert!(err("rate_hz = 10\n[watchdog]\ntimeout_ms = -1").contains("[watchdog] timeout_ms: must be > 0"));
    assert!(err("rate_hz = 10\n[divergence]\nmax_state_norm = 0").contains("[divergence] max_state_norm: must be > 0"));
    assert!(err("rate_hz = 10\n[recording]\nring_capacity = 0").contains("[recording] ring_capacity:"));
    assert!(err("rate_hz = 10\n[transports.zenoh]\nenabled = true\nmode = \"client\"")
        .contains("[transports.zenoh] connect:"));
    assert!(err("rate_hz = 10\noverrun_policy = \"later\"")
        .contains("overrun_policy: expected one of skip | catch-up | fault"));
    assert!(err("rate_hz = 10\n[transports]\nros = {}").contains("ros"));
    // Override dynamics replace the default's: coefficients in the default, bandwidth in the override.
    let c = parse_config(
        "rate_hz = 10\n[actuators.default]\na0 = 8000.0\na1 = 800.0\na2 = 40.0\n[actuators.x]\nbandwidth_rad_s = 10.0",
        "plant.toml",
        base,
    )
    .unwrap();
    assert_eq!(c.actuators.per_surface["x"].dynamics, ActuatorDynamics::third_order_butterworth(10.0));
    assert_eq!(c.actuators.default.dynamics, ActuatorDynamics::ThirdOrder { a0: 8000.0, a1: 800.0, a2: 40.0 });
    // Defaults.
    let c = parse_config("rate_hz = 250", "plant.toml", base).unwrap();
    assert_eq!(c.plant_id, "plant0");
    assert_eq!(c.model, None);
    assert_eq!(c.watchdog.policy, WatchdogPolicy::ReturnToTrim);
    assert_eq!(c.recording.ring_rows, 8192);
    assert_eq!(c.wait, WaitStrategy::SlicesSpin { slice_ns: 100_000, margin_ns: 100_000 });
    assert_eq!(c.wait, WaitStrategy::default());
    assert_eq!(c.mode, Mode::FreeRunning);
    // Wait strategies.
    assert!(err("rate_hz = 10
wait = \"spin\"")
    .contains("plant.toml: wait: expected one of sleep | sleep-spin | slices"));
    // The configuration offers exactly the pacer's table, and checks its parameters whichever
    // strategy is chosen.
    let names: Vec<&str> = WaitStrategy::all(WaitParams::default()).iter().map(|w| w.as_str()).collect();
    assert!(err("rate_hz = 10\nwait = \"spin\"")
        .contains(&format!("wait: expected one of {}, got \"spin\"", names.join(" | "))));
    assert!(err("rate_hz = 10\nwait = \"sleep\"\nsleep_slice_us = -1").contains("sleep_slice_us: must be > 0"));
    assert!(err("rate_hz = 10
spin_margin_us = 0")
    .contains("spin_margin_us: must be > 0"));
    let c = parse_config(
        "rate_hz = 10
wait = \"sleep-spin\"
spin_margin_us = 50",
        "plant.toml",
        base,
    )
    .unwrap();
    assert_eq!(c.wait, WaitStrategy::SleepSpin { margin_ns: 50_000 });
    assert_eq!(c.runtime_settings().wait, c.wait);
    let c = parse_config(
        "rate_hz = 10
wait = \"slices\"
sleep_slice_us = 20",
        "plant.toml",
        base,
    )
    .unwrap();
    assert_eq!(c.wait, WaitStrategy::Slices { slice_ns: 20_000 });
    // slices-spin: its own default margin; the spin is at most a quarter of the period.
    let c = parse_config("rate_hz = 10000\nwait = \"slices-spin\"", "plant.toml", base).unwrap();
    assert_eq!(c.wait, WaitStrategy::SlicesSpin { slice_ns: 100_000, margin_ns: 100_000 });
    assert_eq!((c.wait.spin_margin_ns(1_000_000), c.wait.spin_margin_ns(100_000)), (100_000, 25_000));
    let c = parse_config("rate_hz = 10\nwait = \"slices-spin\"\nspin_margin_us = 30", "plant.toml", base).unwrap();
    assert_eq!(c.wait, WaitStrategy::SlicesSpin { slice_ns: 100_000, margin_ns: 30_000 });
}

/// Command-line overrides go through the same validation, named by their flag; the file as
/// written must be valid too.
#[test]
fn overrides_are_validated_with_the_file_and_named_by_their_flag() {
    let base = Path::new("/cfg");
    let with = |t: &str, o: &Overrides| parse_config_with(t, "plant.toml", base, o);
    let o = Overrides { mode: Some("warp".into()), ..Overrides::default() };
    let e = with("rate_hz = 10", &o).unwrap_err().to_string();
    assert_eq!(e, "--mode: expected one of free_running | lockstep | batch, got \"warp\"");
    let o = Overrides { rate_hz: Some(0.0), ..Overrides::default() };
    assert_eq!(with("rate_hz = 10", &o).unwrap_err().to_string(), "--rate: must be > 0, got 0");
    let o = Overrides {
        mode: Some("lockstep".into()),
        rate_hz: Some(250.0),
        state_decimation: Some(4),
        ..Overrides::default()
    };
    let c = with("rate_hz = 10\nmode = \"batch\"", &o).unwrap();
    assert_eq!((c.mode, c.rate_hz, c.state_decimation), (Mode::Lockstep, 250.0, 4));
    // A broken file value is reported even when a flag replaces it.
    let o = Overrides { mode: Some("batch".into()), ..Overrides::default() };
    let e = with("rate_hz = 10\nmode = \"fast\"", &o).unwrap_err().to_string();
    assert!(e.starts_with("plant.toml: mode: expected one of"), "{e}");
    // The zenoh flags switch zenoh on and replace the file's lists.
    let o = Overrides {
        zenoh_enabled: Some(true),
        zenoh_listen: vec!["tcp/127.0.0.1:9".into()],
        iceoryx2_enabled: Some(false),
        ..Overrides::default()
    };
    let c = with(
        "rate_hz = 10\n[transports.zenoh]\nlisten = [\"tcp/0.0.0.0:7447\"]\n[transports.iceoryx2]\nenabled = true",
        &o,
    )
    .unwrap();
    assert!(c.transports.zenoh.enabled && !c.transports.iceoryx2_enabled);
    assert_eq!(c.transports.zenoh.listen, ["tcp/127.0.0.1:9"]);
    let o = Overrides { zenoh_listen: vec!["nonsense".into()], zenoh_enabled: Some(true), ..Overrides::default() };
    assert!(with("rate_hz = 10", &o).unwrap_err().to_string().starts_with("--zenoh-listen: endpoint must look like"));
}
