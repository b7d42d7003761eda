//! The live view: `aeroplant foxglove` against a running plant, checked by an independent
//! Foxglove WebSocket client (`tools/python/foxglove_client.py`, written from the protocol
//! description), and the MCAP recording of the same run read by the `mcap` Python reader.
//!
//! * The bridge advertises the plant's channels with their JSON Schemas; the client subscribes
//!   and receives states at the plant rate; every value equals the plant's own State received
//!   directly over zenoh (same epoch and step), and the first state after a reset to a known
//!   initial condition carries that condition exactly.
//! * The recording has the same topics, schema names and schema texts as the live channels.
//! * Every message path of the shipped layout (`tools/foxglove/aeroplant.layout.json`) names
//!   an advertised topic and a field of its schema.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command as Cmd;
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::harness::{daemon_args, free_port, python, root, start_daemon, stop_daemon, zenoh_client, Names, Proc};

fn bridge(n: &Names, port: u16, extra: &[&str]) -> Proc {
    let mut cmd = Cmd::new(env!("CARGO_BIN_EXE_aeroplant"));
    cmd.args(["foxglove", "--plant-id", &n.plant_id, "--zenoh-connect", &n.endpoint(), "--port", &port.to_string()]);
    cmd.args(extra);
    let mut p = Proc::spawn("foxglove", cmd, Duration::from_secs(300));
    p.wait_line("foxglove: ws://", Duration::from_secs(60));
    p
}

/// Runs the Python client; returns its JSON output.
fn client(port: u16, args: &[&str]) -> Value {
    let out = Cmd::new(python())
        .arg(root().join("tools/python/foxglove_client.py"))
        .args(["--url", &format!("ws://127.0.0.1:{port}")])
        .args(args)
        .output()
        .expect("python");
    assert!(
        out.status.success(),
        "foxglove_client.py failed ({:?}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("client output is JSON")
}

/// (topic → (schema name, schema encoding, message encoding, schema text)) of an MCAP file.
fn mcap_channels(path: &Path) -> BTreeMap<String, (String, String, String, String)> {
    let script = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    s = make_reader(f).get_summary()
out = {}
for c in s.channels.values():
    sc = s.schemas[c.schema_id]
    out[c.topic] = [sc.name, sc.encoding, c.message_encoding, sc.data.decode()]
print(json.dumps(out))
"#;
    let out = Cmd::new(python()).args(["-c", script]).arg(path).output().expect("python");
    assert!(out.status.success(), "mcap reader: {}", String::from_utf8_lossy(&out.stderr));
    let v: BTreeMap<String, Vec<String>> = serde_json::from_slice(&out.stdout).expect("json");
    v.into_iter().map(|(k, f)| (k, (f[0].clone(), f[1].clone(), f[2].clone(), f[3].clone()))).collect()
}

/// Every `/topic.field...` message path in the layout.
fn layout_paths(layout: &Value) -> Vec<String> {
    let mut out = Vec::new();
    for (_, panel) in layout["configById"].as_object().expect("configById") {
        if let Some(paths) = panel.get("paths").and_then(Value::as_array) {
            out.extend(paths.iter().filter_map(|p| p["value"].as_str().map(str::to_string)));
        }
        if let Some(t) = panel.get("topicPath").and_then(Value::as_str) {
            out.push(t.to_string());
        }
    }
    out
}

/// Splits `/a/b.c.d` into (`/a/b`, [`c`, `d`]).
fn split_path(p: &str) -> (String, Vec<String>) {
    let slash = p.rfind('/').unwrap_or(0);
    match p[slash..].find('.') {
        Some(dot) => {
            let (t, f) = p.split_at(slash + dot);
            (t.to_string(), f[1..].split('.').map(str::to_string).collect())
        }
        None => (p.to_string(), Vec::new()),
    }
}

#[test]
fn foxglove_bridge_serves_the_plant_and_matches_its_recording() {
    let n = Names::new("foxglove_bridge");
    let dir = std::env::temp_dir().join(format!("aeroplant-fox-{}", n.plant_id));
    std::fs::create_dir_all(&dir).expect("tmp");
    let mcap = dir.join("run.mcap");
    let mut args = daemon_args(&n, "free_running");
    args.extend(["--rate", "200", "--mcap", mcap.to_str().expect("utf-8")].map(String::from));
    let d = start_daemon(&n.plant_id, &args);
    let port = free_port(28765);
    let b = bridge(&n, port, &[]);

    // The client collects 2.5 s of every channel while this test resets the plant, paused, to
    // a known initial condition and lets it run again.
    let py = std::thread::spawn(move || client(port, &["--duration", "2.5", "--timeout", "30"]));
    let mut z = zenoh_client(&n);
    std::thread::sleep(Duration::from_millis(800));
    assert!(z.pause().expect("pause").ok);
    assert!(z.set_initial_condition(&[("theta", 0.02), ("beta", -0.01)]).expect("ic").ok);
    let first = z.reset_and_wait().expect("reset");
    assert_eq!(first.step_index, 0);
    assert!(z.resume().expect("resume").ok);
    let mut direct: BTreeMap<(u32, u64), Vec<f64>> = BTreeMap::new();
    direct.insert((first.epoch, first.step_index), first.values.clone());
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1200) {
        if let Some(s) = z.recv_state(Duration::from_millis(100)).expect("state") {
            direct.insert((s.epoch, s.step_index), s.values.clone());
        }
    }
    let live = py.join().expect("client thread");
    let info = z.info().clone();
    drop(z);
    stop_daemon(d, libc::SIGTERM);
    drop(b);

    // Channels: every output kind of the bundled model, command, flags, status, info.
    let channels = live["channels"].as_array().expect("channels");
    let by_topic: BTreeMap<String, &Value> =
        channels.iter().map(|c| (c["topic"].as_str().expect("topic").to_string(), c)).collect();
    for t in ["state", "modal", "surfaces", "sensors", "gust", "command", "flags", "status", "info"] {
        let c = by_topic.get(&format!("/aeroplant/{t}")).unwrap_or_else(|| panic!("/aeroplant/{t} not advertised"));
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        assert_eq!(c["schema_is_valid_json"], true);
    }
    assert!(live["server"]["capabilities"].as_array().expect("caps").iter().any(|c| c == "time"));

    // Rate: the plant's, by log time (simulated time) and by arrival.
    let states = live["messages"]["/aeroplant/state"].as_array().expect("state messages");
    let rate = live["rate_hz"]["/aeroplant/state"].as_f64().expect("rate");
    let recv = live["receive_rate_hz"]["/aeroplant/state"].as_f64().unwrap_or(0.0);
    eprintln!("{} states, log-time rate {rate:.1} Hz, arrival rate {recv:.1} Hz (plant 200 Hz)", states.len());
    // Counts over wall time hold with wide margins (a loaded 2-core machine delays the Python
    // client, not the SCHED_FIFO plant); exact timing is checked on log time below.
    assert!(states.len() >= 250, "only {} states in 2.5 s at 200 Hz", states.len());
    // The overall log-time rate includes the pause and the reset (the new epoch continues the
    // timeline from the last state before it); within the epoch after the reset, steps and log
    // times must advance together at exactly the plant's dt.
    assert!(rate > 190.0 && rate < 215.0, "log-time rate {rate}");
    // (A control op that changes the state republishes it, so a step may repeat; it never goes
    // back.)
    let mut after: Vec<(u64, u64)> = states
        .iter()
        .filter(|m| m["payload"]["epoch"].as_u64() == Some(first.epoch as u64))
        .map(|m| (m["payload"]["step_index"].as_u64().expect("step"), m["log_time_ns"].as_u64().expect("log time")))
        .collect();
    for w in after.windows(2) {
        assert!(w[1].0 >= w[0].0, "steps out of order after the reset: {w:?}");
        assert!(w[1].0 > w[0].0 || w[1].1 == w[0].1, "a repeated step with another log time: {w:?}");
    }
    after.dedup();
    assert!(after.len() > 150, "only {} states after the reset", after.len());
    let ((s0, t0_ns), (s1, t1_ns)) = (after[0], after[after.len() - 1]);
    assert_eq!(t1_ns - t0_ns, (s1 - s0) * 5_000_000, "log time = steps x 5 ms within an epoch");
    let missing = (s1 - s0 + 1) as usize - after.len();
    assert!(missing * 100 <= after.len(), "{missing} of {} states after the reset not served", s1 - s0 + 1);
    assert!(recv > 100.0 && recv < 300.0, "arrival rate {recv}");

    // Values: the known initial condition, and bit-equality with the direct zenoh states.
    let names: Vec<&str> = info.outputs.iter().map(|o| o.name.as_str()).collect();
    // The reset's state as the plant published it (the direct zenoh client's: on a loaded
    // machine the bridge, a subscriber behind the plant, may skip that one state, whose values
    // the bit-equality below then covers for every state it did serve).
    let ic = |f: &str| names.iter().position(|n| *n == f).map_or(f64::NAN, |i| first.values[i]);
    // The outputs are C x0 of the initial state: exact for θ, to rounding for β (its output row
    // is not a pure selection in the stability-axis model).
    let near = |f: &str, want: f64| {
        let got = ic(f);
        assert!((got - want).abs() <= 4.0 * f64::EPSILON * want.abs().max(1e-300), "{f}: {got} vs {want}");
    };
    near("theta", 0.02);
    near("beta", -0.01);
    // u is zero up to the rounding of the same output row (its scale: w, about V·θ).
    let (u, w) = (ic("u"), ic("w"));
    assert!(u.abs() <= 8.0 * f64::EPSILON * w.abs(), "u = {u} at the initial condition");
    assert!(
        states.iter().any(|m| m["payload"]["epoch"].as_u64() == Some(first.epoch as u64)),
        "the bridge serves the states after the reset"
    );
    let mut compared = 0;
    for topic in ["state", "modal", "surfaces", "sensors", "gust"] {
        for m in live["messages"][format!("/aeroplant/{topic}")].as_array().expect("messages") {
            let p = &m["payload"];
            let key = (p["epoch"].as_u64().expect("epoch") as u32, p["step_index"].as_u64().expect("step"));
            let Some(values) = direct.get(&key) else { continue };
            for (field, v) in p.as_object().expect("object") {
                if let Some(i) = names.iter().position(|n| n == field) {
                    assert_eq!(v.as_f64(), Some(values[i]), "{topic}.{field} at {key:?}");
                    compared += 1;
                }
            }
        }
    }
    eprintln!("{compared} values compared with the direct zenoh states");
    assert!(compared > 100 * names.len(), "only {compared} values compared");
    let status = live["messages"]["/aeroplant/status"].as_array().expect("status");
    assert!(!status.is_empty() && status[0]["payload"]["plant_id"] == n.plant_id.as_str());
    let info_msgs = live["messages"]["/aeroplant/info"].as_array().expect("info");
    assert!(!info_msgs.is_empty() && info_msgs[0]["payload"]["outputs"].as_array().map(Vec::len) == Some(names.len()));

    // The recording: the same topics with the same schemas (all but the live-only ones).
    let rec = mcap_channels(&mcap);
    let recorded: Vec<&String> = rec.keys().collect();
    eprintln!("recorded topics: {recorded:?}");
    for t in ["state", "modal", "surfaces", "sensors", "gust", "command", "info"] {
        let topic = format!("/aeroplant/{t}");
        let (name, enc, msg_enc, schema) = rec.get(&topic).unwrap_or_else(|| panic!("{topic} not recorded"));
        let c = by_topic[&topic];
        assert_eq!(c["schemaName"].as_str(), Some(name.as_str()), "{topic}");
        assert_eq!(c["schemaEncoding"].as_str(), Some(enc.as_str()), "{topic}");
        assert_eq!(c["encoding"].as_str(), Some(msg_enc.as_str()), "{topic}");
        assert_eq!(c["schema"].as_str(), Some(schema.as_str()), "{topic}: schema differs from the live one");
    }

    // The layout: every path names an advertised topic and a field of its schema.
    let layout: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tools/foxglove/aeroplant.layout.json")).expect("layout"),
    )
    .expect("layout JSON");
    let paths = layout_paths(&layout);
    assert!(paths.len() >= 20, "layout has {} paths", paths.len());
    for p in &paths {
        let (topic, fields) = split_path(p);
        let c = by_topic.get(&topic).unwrap_or_else(|| panic!("layout path {p}: topic {topic} is not advertised"));
        let mut schema: Value = serde_json::from_str(c["schema"].as_str().expect("schema")).expect("schema JSON");
        for f in &fields {
            schema = schema["properties"].get(f).cloned().unwrap_or_else(|| panic!("layout path {p}: no field {f}"));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    crate::harness::remove_global_mgmt(&n.prefix);
}

/// The client's own check against its in-process protocol server (so a failure of the test
/// above can be told apart from a broken client).
#[test]
fn foxglove_client_self_test() {
    let out = Cmd::new(python())
        .arg(root().join("tools/python/foxglove_client.py"))
        .arg("--self-test")
        .output()
        .expect("python");
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

/// A plant that is not there: one line naming it, exit status 2, within the wait.
#[test]
fn foxglove_bridge_without_a_plant_says_so() {
    let n = Names::new("foxglove_absent");
    let out = Cmd::new(env!("CARGO_BIN_EXE_aeroplant"))
        .args(["foxglove", "--plant-id", &n.plant_id, "--zenoh-connect", &n.endpoint(), "--port", "0", "--wait-s", "2"])
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains(&n.plant_id), "{err}");
}
