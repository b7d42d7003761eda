//! JSON messages: golden strings (the README examples), round trips, errors.

use aeroplant_proto::{
    decode_json, encode_json, outputs, Control, ControlReply, Counters, Info, Mode, OutputInfo, ProtoError, Status,
    SurfaceInfo, Timing, MAX_JSON_LEN, MAX_VALUES, PROTOCOL_VERSION,
};

fn info() -> Info {
    Info {
        plant_id: "plant0".into(),
        protocol_version: PROTOCOL_VERSION,
        model_hash: "9f2c".into(),
        dt_s: 0.001,
        dt_ns: 1_000_000,
        rate_hz: 1000.0,
        mode: Mode::Lockstep,
        surfaces: vec![SurfaceInfo {
            name: "elevator".into(),
            unit: "rad".into(),
            min_rad: -0.35,
            max_rad: 0.35,
            rate_limit_rad_s: 1.0,
        }],
        outputs: vec![
            OutputInfo { name: "u".into(), unit: "m/s".into(), label: None },
            OutputInfo { name: "eta_1".into(), unit: "1".into(), label: Some("E01".into()) },
            OutputInfo { name: "delta_elevator".into(), unit: "rad".into(), label: None },
        ],
        n_states: 12,
        fit: None,
        unstable_modes: vec![],
        flight: None,
    }
}

const INFO_JSON: &str = r#"{"plant_id":"plant0","protocol_version":2,"model_hash":"9f2c","dt_s":0.001,"dt_ns":1000000,"rate_hz":1000.0,"mode":"lockstep","surfaces":[{"name":"elevator","unit":"rad","min_rad":-0.35,"max_rad":0.35,"rate_limit_rad_s":1.0}],"outputs":[{"name":"u","unit":"m/s"},{"name":"eta_1","unit":"1","label":"E01"},{"name":"delta_elevator","unit":"rad"}],"n_states":12}"#;

fn status() -> Status {
    Status {
        plant_id: "plant0".into(),
        step_index: 1500,
        sim_time_s: 1.5,
        mode: Mode::FreeRunning,
        paused: false,
        diverged: false,
        watchdog_active: true,
        counters: Counters {
            commands_accepted: 1490,
            rejected_stale: 1,
            rejected_duplicate: 2,
            rejected_nonfinite: 3,
            rejected_length: 4,
            rejected_range: 5,
            rejected_decode: 6,
            rejected_version: 7,
            rejected_future_step: 8,
            control_ok: 9,
            control_refused: 10,
            control_rate_limited: 11,
        },
        timing: Timing {
            lateness_p50_ns: 30_000,
            lateness_p99_ns: 90_000,
            lateness_p999_ns: 2_000_000,
            lateness_max_ns: 5_000_000,
            deadline_misses: 12,
            overruns: 13,
            host_stall_misses: 1,
            compute_p50_ns: 3_000,
            compute_max_ns: 40_000,
        },
        unstable_modes: vec![],
        transport: None,
        flight: None,
    }
}

const STATUS_JSON: &str = r#"{"plant_id":"plant0","step_index":1500,"sim_time_s":1.5,"mode":"free_running","paused":false,"diverged":false,"watchdog_active":true,"counters":{"commands_accepted":1490,"rejected_stale":1,"rejected_duplicate":2,"rejected_nonfinite":3,"rejected_length":4,"rejected_range":5,"rejected_decode":6,"rejected_version":7,"rejected_future_step":8,"control_ok":9,"control_refused":10,"control_rate_limited":11},"timing":{"lateness_p50_ns":30000,"lateness_p99_ns":90000,"lateness_p999_ns":2000000,"lateness_max_ns":5000000,"deadline_misses":12,"overruns":13,"host_stall_misses":1,"compute_p50_ns":3000,"compute_max_ns":40000}}"#;

#[test]
fn info_golden_json() {
    let b = encode_json(&info()).unwrap();
    assert_eq!(std::str::from_utf8(&b).unwrap(), INFO_JSON);
    let d: Info = decode_json(INFO_JSON.as_bytes()).unwrap();
    assert_eq!(d, info());
    d.check_protocol().unwrap();
    assert_eq!(d.surface_index("elevator"), Some(0));
    assert_eq!(d.output_index("delta_elevator"), Some(2));
    assert_eq!(d.outputs[1].label.as_deref(), Some("E01"));
    assert_eq!(d.output_index("nope"), None);
}

#[test]
fn info_fit_summary_round_trips_and_is_optional() {
    // A plant without a fit (and an older plant) sends no "fit" key: the golden JSON above.
    let mut i = info();
    i.fit = Some(aeroplant_proto::FitSummary {
        method: "roger".into(),
        n_lag_states: 69,
        lag_roots: vec![0.0579, 0.2081],
        k_fit_max: Some(2.0),
        gate_root_error: Some(0.0053),
        gate_crossing_error: None,
        gate_response_error: Some(0.0066),
        gate_passed: Some(true),
    });
    let b = encode_json(&i).unwrap();
    let text = std::str::from_utf8(&b).unwrap();
    assert!(text.ends_with(r#","n_states":12,"fit":{"method":"roger","n_lag_states":69,"lag_roots":[0.0579,0.2081],"k_fit_max":2.0,"gate_root_error":0.0053,"gate_crossing_error":null,"gate_response_error":0.0066,"gate_passed":true}}"#), "{text}");
    let d: Info = decode_json(&b).unwrap();
    assert_eq!(d, i);
}

#[test]
fn info_of_another_version_is_detected() {
    let mut i = info();
    i.protocol_version = 3;
    let i: Info = decode_json(&encode_json(&i).unwrap()).unwrap();
    assert_eq!(
        i.check_protocol().unwrap_err().to_string(),
        "protocol version mismatch in Info: message is v3, this build speaks v2"
    );
}

#[test]
fn status_golden_json() {
    let b = encode_json(&status()).unwrap();
    assert_eq!(std::str::from_utf8(&b).unwrap(), STATUS_JSON);
    assert_eq!(decode_json::<Status>(STATUS_JSON.as_bytes()).unwrap(), status());
}

#[test]
fn control_golden_json() {
    let cases = [
        (Control::Reset, r#"{"op":"reset"}"#),
        (Control::Pause, r#"{"op":"pause"}"#),
        (Control::Resume, r#"{"op":"resume"}"#),
        (
            Control::SetInitialCondition { values: vec![("theta".into(), 0.01), ("u".into(), 1.5)] },
            r#"{"op":"set_initial_condition","values":[["theta",0.01],["u",1.5]]}"#,
        ),
        (Control::Step { steps: 10 }, r#"{"op":"step","steps":10}"#),
    ];
    for (c, j) in cases {
        assert_eq!(String::from_utf8(encode_json(&c).unwrap()).unwrap(), j);
        assert_eq!(decode_json::<Control>(j.as_bytes()).unwrap(), c);
    }
    // steps defaults to 1; whitespace and unknown extra fields are fine
    assert_eq!(decode_json::<Control>(br#"{"op":"step"}"#).unwrap(), Control::Step { steps: 1 });
    assert_eq!(decode_json::<Control>(b" { \"op\" : \"reset\", \"by\": \"ci\" } ").unwrap(), Control::Reset);
}

#[test]
fn control_reply_golden_json() {
    assert_eq!(encode_json(&ControlReply::ok()).unwrap(), br#"{"ok":true,"reason":""}"#);
    let r = ControlReply::refused("step is only allowed in lockstep or while paused");
    let j = br#"{"ok":false,"reason":"step is only allowed in lockstep or while paused"}"#;
    assert_eq!(encode_json(&r).unwrap(), j);
    assert_eq!(decode_json::<ControlReply>(j).unwrap(), r);
}

#[test]
fn json_errors() {
    for (bad, what) in [
        (&b""[..], "Control"),
        (b"{", "Control"),
        (br#"{"op":"explode"}"#, "Control"),
        (br#"{"values":[]}"#, "Control"),
        (br#"{"op":"step","steps":-1}"#, "Control"),
        (br#"{"op":"set_initial_condition","values":[["u",null]]}"#, "Control"),
        (b"\xff\xfe", "Control"),
    ] {
        let e = decode_json::<Control>(bad).unwrap_err();
        assert!(matches!(&e, ProtoError::Json { what: w, .. } if *w == what), "{e}");
        assert!(e.to_string().starts_with("invalid JSON Control: "), "{e}");
    }
    let e = decode_json::<Info>(br#"{"plant_id":"p"}"#).unwrap_err();
    assert!(e.to_string().contains("missing field"), "{e}");
    let big = vec![b' '; MAX_JSON_LEN + 1];
    assert_eq!(
        decode_json::<Status>(&big).unwrap_err().to_string(),
        format!("Status too large: {} bytes, the maximum is {MAX_JSON_LEN}", MAX_JSON_LEN + 1)
    );
    // binary garbage never panics
    let mut x = 77u64;
    for _ in 0..2000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let b = x.to_le_bytes();
        let _ = decode_json::<Info>(&b);
        let _ = decode_json::<Control>(&b);
    }
}

#[test]
fn output_naming_convention() {
    let o = outputs::standard(2, &["elevator", "aileron"]);
    let names: Vec<_> = o.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "u",
            "w",
            "q",
            "theta",
            "beta",
            "p",
            "r",
            "phi",
            "eta_1",
            "eta_2",
            "eta_dot_1",
            "eta_dot_2",
            "delta_elevator",
            "delta_aileron"
        ]
    );
    let units: Vec<_> = o.iter().map(|o| o.unit.as_str()).collect();
    assert_eq!(
        units,
        ["m/s", "m/s", "rad/s", "rad", "rad", "rad/s", "rad/s", "rad", "1", "1", "1/s", "1/s", "rad", "rad"]
    );
    assert_eq!(outputs::count(2, 2), 14);
    assert!(outputs::count(100, 16) <= MAX_VALUES);
}
