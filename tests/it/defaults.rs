//! The plant side's defaults live once, in `aeroplant::defaults`: the validated spec of a file
//! that states only its rate, the built-in spec of `aeroplant run` without a file, and the
//! library's `Default` impls must all say what those constants say; and no plant-side module
//! repeats one of their literals.

use std::path::Path;

use aeroplant::config::{builtin_with, parse_config, Overrides};
use aeroplant::defaults as d;
use aeroplant::plant::actuator::ActuatorDynamics;
use aeroplant::runtime::record::RecorderSettings;
use aeroplant::runtime::{
    OverrunPolicy, RealtimeSettings, RuntimeSettings, WaitStrategy, WatchdogPolicy, WatchdogSettings,
};

#[test]
fn a_file_with_only_its_rate_gets_every_default() {
    let s = parse_config("rate_hz = 250.0\n", "plant.toml", Path::new(".")).unwrap();
    assert_eq!(s.plant_id, d::PLANT_ID);
    assert_eq!(s.mode, d::MODE);
    assert_eq!(s.overrun_policy.as_str(), d::OVERRUN_POLICY);
    assert_eq!(s.wait.as_str(), d::WAIT);
    assert_eq!(s.wait, WaitStrategy::from_name(d::WAIT).unwrap());
    assert_eq!(s.state_decimation, d::STATE_DECIMATION);
    assert_eq!(s.allow_unstable, d::ALLOW_UNSTABLE);
    assert_eq!(
        (s.realtime.sched_fifo, s.realtime.priority, s.realtime.mlockall, s.realtime.cpu),
        (d::SCHED_FIFO, d::SCHED_PRIORITY, d::MLOCKALL, None)
    );
    let a = &s.actuators.default;
    assert_eq!(a.dynamics, ActuatorDynamics::third_order_butterworth(d::ACTUATOR_BANDWIDTH_RAD_S));
    assert_eq!(
        (a.limits.min, a.limits.max, a.limits.rate, a.trim),
        (d::ACTUATOR_MIN_RAD, d::ACTUATOR_MAX_RAD, d::ACTUATOR_RATE_RAD_S, d::ACTUATOR_TRIM_RAD)
    );
    assert_eq!(s.watchdog.timeout_ns, (d::WATCHDOG_TIMEOUT_MS * 1e6) as u64);
    assert_eq!(s.watchdog.policy.as_str(), d::WATCHDOG_POLICY);
    assert_eq!(s.max_state_norm, d::MAX_STATE_NORM);
    assert_eq!(s.recording.ring_rows, d::RING_ROWS);
    assert!(!s.transports.zenoh.enabled && !s.transports.iceoryx2_enabled, "a file lists the transports it wants");
    assert!(s.transports.zenoh.listen.is_empty(), "the transport adds {} itself", d::ZENOH_LISTEN);
}

#[test]
fn the_library_defaults_are_the_spec_defaults() {
    let s = parse_config(&format!("rate_hz = {}\n", d::RATE_HZ), "plant.toml", Path::new(".")).unwrap();
    assert_eq!(RealtimeSettings::default(), s.realtime);
    assert_eq!(WatchdogSettings::default(), s.watchdog);
    assert_eq!(WatchdogPolicy::default(), s.watchdog.policy);
    assert_eq!(OverrunPolicy::default(), s.overrun_policy);
    assert_eq!(WaitStrategy::default(), s.wait);
    assert_eq!(RecorderSettings::default(), s.recording);
    let r = RuntimeSettings::default();
    let from_spec = s.runtime_settings();
    assert_eq!(
        (r.mode, r.overrun_policy, r.wait, r.watchdog, r.state_decimation, r.realtime),
        (
            from_spec.mode,
            from_spec.overrun_policy,
            from_spec.wait,
            from_spec.watchdog,
            from_spec.state_decimation,
            from_spec.realtime
        )
    );
    assert_eq!(aeroplant::plant::actuator::ActuatorSpec::default(), s.actuators.default);
}

#[test]
fn the_builtin_spec_is_the_defaults_at_the_default_rate_with_both_transports() {
    let b = builtin_with(&Overrides::default()).unwrap();
    assert_eq!(b.rate_hz, d::RATE_HZ);
    assert_eq!(b.source, aeroplant::config::BUILTIN_SOURCE);
    assert_eq!(
        (b.transports.zenoh.enabled, b.transports.iceoryx2_enabled),
        (d::RUN_WITHOUT_FILE_TRANSPORTS, d::RUN_WITHOUT_FILE_TRANSPORTS)
    );
    // Flags go through the same validation as for a file.
    let bad = builtin_with(&Overrides { rate_hz: Some(-1.0), ..Default::default() }).unwrap_err();
    assert_eq!(bad.to_string(), "--rate: must be > 0, got -1");
    let o = builtin_with(&Overrides { rate_hz: Some(500.0), allow_unstable: true, ..Default::default() }).unwrap();
    assert_eq!((o.rate_hz, o.allow_unstable), (500.0, true));
}

/// Code of a source file without comments, without its `#[cfg(test)]` tail and without
/// named constants (another constant may have the same value, e.g. a threshold of 20 µs: a name
/// is what the rule asks for).
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or_default();
    text.lines()
        .map(|l| l.split("//").next().unwrap_or_default())
        .filter(|l| !(l.trim_start().starts_with("pub const ") || l.trim_start().starts_with("const ")))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The literal of every `pub const NAME: T = LITERAL;` of `defaults.rs` that is distinctive
/// enough to search for (strings, and numbers of four or more characters).
fn default_literals(defaults_rs: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in defaults_rs.lines() {
        let Some(rest) = line.strip_prefix("pub const ") else { continue };
        let Some((name, value)) = rest.split_once('=') else { continue };
        let name = name.split(':').next().unwrap_or_default().trim().to_string();
        let value = value.trim().trim_end_matches(';').trim().to_string();
        let string = value.starts_with('"');
        let number = value.chars().next().is_some_and(|c| c.is_ascii_digit() || c == '-');
        if (string && value.len() > 2) || (number && value.len() >= 4) {
            out.push((name, value));
        }
    }
    out
}

#[test]
fn no_plant_side_module_repeats_a_default_literal() {
    let root = crate::harness::root();
    let defaults_rs = std::fs::read_to_string(root.join("src/defaults.rs")).unwrap();
    let lits = default_literals(&defaults_rs);
    assert!(lits.len() >= 15, "parsed only {} literals from src/defaults.rs", lits.len());
    // Where a default could be restated: the config, the daemon and its transports, the runtime,
    // the plant, the commands that build plants (simulate, fmu) and the bridge.
    let mut files = vec![
        "src/config.rs",
        "src/daemon.rs",
        "src/fmu.rs",
        "src/main.rs",
        "src/cli/simulate.rs",
        "src/cli/fmu.rs",
        "src/plant/actuator.rs",
        "src/plant/discrete.rs",
    ]
    .into_iter()
    .map(|f| root.join(f))
    .collect::<Vec<_>>();
    for dir in ["src/runtime", "src/transport", "src/bridge"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            files.push(e.unwrap().path());
        }
    }
    let mut found = Vec::new();
    for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "rs")) {
        let text = code(&std::fs::read_to_string(f).unwrap());
        for (name, lit) in &lits {
            // Strings as they are; numbers as whole tokens (not part of a longer number).
            let hit = text.match_indices(lit.as_str()).any(|(i, _)| {
                lit.starts_with('"') || {
                    let before = text[..i].chars().next_back();
                    let after = text[i + lit.len()..].chars().next();
                    let part = |c: Option<char>| c.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.');
                    !part(before) && !part(after)
                }
            });
            // The configuration words of enum-valued defaults are also the enums' own names.
            let own_word = matches!(name.as_str(), "WAIT" | "OVERRUN_POLICY" | "WATCHDOG_POLICY");
            if hit && !own_word {
                found.push(format!("{}: {lit} (defaults::{name})", f.strip_prefix(&root).unwrap().display()));
            }
        }
    }
    assert!(found.is_empty(), "default literals outside src/defaults.rs:\n{}", found.join("\n"));
}

#[test]
fn the_literal_scan_finds_a_restated_default() {
    // The scan itself: a file that restates a default is caught.
    let lits = default_literals("pub const RING_ROWS: usize = 8192;\npub const PLANT_ID: &str = \"plant0\";\n");
    assert_eq!(lits.len(), 2);
    let text = code("let n = raw.unwrap_or(8192); // fine: 8192 in a comment\nlet id = \"plant0\";");
    assert!(text.contains("8192") && text.contains("\"plant0\""));
    assert!(!code("// only 8192 in a comment").contains("8192"));
}
