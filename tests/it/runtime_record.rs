//! Recorder (ring → writer thread → CSV + MCAP) and offline simulation inputs.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use aeroplant::plant::synthetic::synthetic_aircraft;
use aeroplant::plant::{ActuatorSpec, DiscretePlant, PlantOptions};
use aeroplant::runtime::io::{loopback, NoControl, NullSink};
use aeroplant::runtime::record::{start_recorder, write_rows, RecordLayout, RecorderSettings};
use aeroplant::runtime::{
    simulate, Doublet, DoubletInputs, IncomingCommand, InputTable, Inputs, Io, MockClock, Mode, Runtime,
    RuntimeSettings, SimError,
};

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aeroplant-rec-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn plant() -> DiscretePlant {
    let syn = synthetic_aircraft(2, 1, &["elevator", "aileron"], 8);
    let spec = ActuatorSpec { trim: 0.01, ..Default::default() };
    DiscretePlant::new(&syn.model, &[spec, ActuatorSpec::default()], PlantOptions::new(1e-3)).unwrap()
}

#[test]
fn recorder_writes_csv_and_a_valid_mcap() {
    let dir = tmpdir("basic");
    let p = plant();
    let layout = RecordLayout::from_plant(&p, "plant7");
    let settings =
        RecorderSettings { csv: Some(dir.join("run.csv")), mcap: Some(dir.join("run.mcap")), ring_rows: 4096 };
    let (mut prod, handle) = start_recorder(&settings, &layout).unwrap();
    let ny = layout.outputs.len();
    let mut pushed = 0;
    for k in 1..=1000u64 {
        let y: Vec<f64> = (0..ny).map(|i| (k as f64) * 1e-3 + i as f64 * 0.1 + 1e-17).collect();
        if prod.push(k, k * 1_000_000, &[0.01 + 1e-9 * k as f64, -0.02], &y) {
            pushed += 1;
        }
        if k % 100 == 0 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
    assert!(!prod.push(1, 1, &[0.0], &[0.0]), "wrong shape is refused");
    let sum = handle.finish().unwrap();
    assert_eq!(sum.rows_written, pushed);
    assert_eq!(sum.rows_written + sum.rows_dropped, 1001);

    let csv = std::fs::read_to_string(dir.join("run.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with(
            "step_index,sim_time_s [s],cmd:elevator [rad],cmd:aileron [rad],u [m/s],w [m/s],q [rad/s],theta [rad]"
        ),
        "{header}"
    );
    assert!(
        header.ends_with(
            "delta_elevator [rad],delta_aileron [rad],total_V_m_s [m/s],total_alpha_rad [rad],total_theta_rad [rad]"
        ),
        "{header}"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len() as u64, pushed);
    // Values round-trip bit for bit.
    let f: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(f[0], "1");
    assert_eq!(f[2].parse::<f64>().unwrap().to_bits(), (0.01 + 1e-9f64).to_bits());
    assert_eq!(f[4].parse::<f64>().unwrap().to_bits(), (1e-3 + 1e-17f64).to_bits());

    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    assert_eq!(&bytes[..8], MCAP_MAGIC, "MCAP leading magic");
    assert_eq!(&bytes[bytes.len() - 8..], MCAP_MAGIC, "MCAP trailing magic");
    // The plant's Foxglove channels: one message per row on each output channel and on the
    // command channel, the Info once at log time 0.
    let mut per_topic: std::collections::BTreeMap<String, Vec<(u64, serde_json::Value)>> = Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json", "{}", m.channel.topic);
        let s = m.channel.schema.as_ref().unwrap();
        assert_eq!(s.encoding, "jsonschema", "{}", m.channel.topic);
        let kind = m.channel.topic.strip_prefix("/aeroplant/").expect("topic under /aeroplant/");
        let title = format!("aeroplant.{}{}", kind[..1].to_uppercase(), &kind[1..]);
        assert_eq!(s.name, title, "{}", m.channel.topic);
        assert_eq!(m.channel.metadata.get("plant_id").map(String::as_str), Some("plant7"));
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        per_topic.entry(m.channel.topic.clone()).or_default().push((m.log_time, v));
    }
    let topics: Vec<&str> = per_topic.keys().map(String::as_str).collect();
    assert_eq!(
        topics,
        ["/aeroplant/command", "/aeroplant/info", "/aeroplant/modal", "/aeroplant/state", "/aeroplant/surfaces"],
        "a model without sensors or gust axes"
    );
    for t in ["/aeroplant/command", "/aeroplant/modal", "/aeroplant/state", "/aeroplant/surfaces"] {
        assert_eq!(per_topic[t].len() as u64, pushed, "{t}");
    }
    let info = &per_topic["/aeroplant/info"];
    assert_eq!(info.len(), 1);
    assert_eq!((info[0].0, info[0].1["plant_id"].as_str()), (0, Some("plant7")));
    let (t, state) = &per_topic["/aeroplant/state"][0];
    assert_eq!((*t, state["step_index"].as_u64(), state["epoch"].as_u64()), (1_000_000, Some(1), Some(0)));
    assert_eq!(state["theta"].as_f64().unwrap(), 1e-3 + 3.0 * 0.1 + 1e-17);
    let (_, cmd) = &per_topic["/aeroplant/command"][0];
    assert_eq!(cmd["deflections_rad"]["elevator"].as_f64().unwrap(), 0.01 + 1e-9);
    assert_eq!(cmd["seq"].as_u64(), Some(0), "a recording does not know command sequence numbers");
    assert!(per_topic["/aeroplant/surfaces"][0].1["delta_aileron"].is_number());
    assert!(per_topic["/aeroplant/modal"][0].1["eta_1"].is_number());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn full_ring_drops_and_counts_without_blocking() {
    let dir = tmpdir("drop");
    let p = plant();
    let layout = RecordLayout::from_plant(&p, "p");
    let settings = RecorderSettings { csv: Some(dir.join("d.csv")), mcap: None, ring_rows: 2 };
    let (mut prod, handle) = start_recorder(&settings, &layout).unwrap();
    let y = vec![0.0; layout.outputs.len()];
    for k in 0..20_000u64 {
        prod.push(k, k, &[0.0, 0.0], &y);
    }
    let dropped = prod.dropped();
    let sum = handle.finish().unwrap();
    assert_eq!(sum.rows_written + sum.rows_dropped, 20_000);
    assert!(sum.rows_dropped >= dropped);
    assert!(sum.rows_dropped > 0, "a 2-row ring cannot keep up with 20000 back-to-back pushes");
    let lines = std::fs::read_to_string(dir.join("d.csv")).unwrap().lines().count() as u64;
    assert_eq!(lines, 1 + sum.rows_written);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn runtime_recording_equals_offline_recording() {
    let dir = tmpdir("equal");
    let n = 400;
    let commands: Vec<Vec<f64>> = (0..n).map(|k| vec![0.01 + 0.02 * ((k / 50) % 2) as f64, -0.01]).collect();

    // Runtime, batch mode, one command per step through the loopback source.
    let p = plant();
    let layout = RecordLayout::from_plant(&p, "eq");
    let rs = RecorderSettings { csv: Some(dir.join("rt.csv")), mcap: Some(dir.join("rt.mcap")), ring_rows: 1024 };
    let (prod, handle) = start_recorder(&rs, &layout).unwrap();
    let mut rt =
        Runtime::new(p, RuntimeSettings { mode: Mode::Batch, ..Default::default() }, MockClock::new(0)).unwrap();
    rt.attach_recorder(prod);
    let (mut tx, mut rx) = loopback::commands(4);
    let stop = AtomicBool::new(false);
    for (k, c) in commands.iter().enumerate() {
        tx.send(IncomingCommand::new(k as u64, k as u64 + 1, 0, c));
        rt.run(&mut Io { commands: &mut rx, states: &mut NullSink, control: &mut NoControl }, &stop, Some(1));
    }
    drop(rt.take_recorder());
    let sum = handle.finish().unwrap();
    assert_eq!((sum.rows_written, sum.rows_dropped), (n, 0));

    // Offline.
    let mut p = plant();
    let sim = simulate(&mut p, Inputs::Rows(&commands), n).unwrap();
    write_rows(Some(&dir.join("off.csv")), Some(&dir.join("off.mcap")), &layout, &sim.rows).unwrap();
    let a = std::fs::read_to_string(dir.join("rt.csv")).unwrap();
    let b = std::fs::read_to_string(dir.join("off.csv")).unwrap();
    assert_eq!(a, b, "runtime and offline CSV identical");
    let ma = std::fs::read(dir.join("off.mcap")).unwrap();
    assert_eq!(&ma[ma.len() - 8..], MCAP_MAGIC);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn doublet_generator_and_offline_run() {
    let d = Doublet { surface: "aileron".into(), amplitude_rad: 0.05, start_s: 0.1, width_s: 0.2 };
    assert_eq!(d.value_at(0.05), 0.0);
    assert_eq!(d.value_at(0.1), 0.05);
    assert_eq!(d.value_at(0.29), 0.05);
    assert_eq!(d.value_at(0.31), -0.05);
    assert_eq!(d.value_at(0.5), 0.0);
    let mut p = plant();
    let gen = DoubletInputs::new(&p, std::slice::from_ref(&d)).unwrap();
    let mut u = [0.0; 2];
    gen.command(150, &mut u);
    assert_eq!(u, [0.01, 0.05], "trim + doublet");
    let f = |k: u64, out: &mut [f64]| gen.command(k, out);
    let sim = simulate(&mut p, Inputs::Fn(&f), 800).unwrap();
    assert_eq!(sim.rows.len(), 800);
    let da = p.output_index("delta_aileron").unwrap();
    let peak = sim.rows.iter().map(|r| r.y[da]).fold(f64::MIN, f64::max);
    let low = sim.rows.iter().map(|r| r.y[da]).fold(f64::MAX, f64::min);
    assert!(peak > 0.04 && low < -0.04, "{peak} {low}");
    assert!(sim.rows.iter().all(|r| r.cmd[0] == 0.01));
    let bad = Doublet { surface: "canard".into(), ..d };
    assert!(matches!(DoubletInputs::new(&p, &[bad]), Err(SimError::UnknownSurface { .. })));
    // Out-of-range commands are refused offline exactly as online.
    let big = |_k: u64, out: &mut [f64]| out[0] = 1.0;
    let e = simulate(&mut p, Inputs::Fn(&big), 3).unwrap_err();
    assert!(e.to_string().contains("step 0"), "{e}");
}

#[test]
fn csv_input_tables() {
    let surfaces = vec!["elevator".to_string(), "aileron".to_string()];
    let trim = [0.01, 0.0];
    let t = InputTable::from_csv_str(
        "# comment\ntime_s [s],cmd:aileron [rad]\n0.0,0.0\n0.005,0.02\n0.010,-0.02\n",
        &surfaces,
        &trim,
    )
    .unwrap();
    let mut u = [0.0; 2];
    let dt = 1e-3;
    t.command(4, dt, &mut u);
    assert_eq!(u, [0.01, 0.0]);
    t.command(5, dt, &mut u);
    assert_eq!(u, [0.01, 0.02], "k·dt = 0.005 hits the row despite rounding");
    t.command(12, dt, &mut u);
    assert_eq!(u, [0.01, -0.02], "last row held");

    let t = InputTable::from_csv_str("step,elevator,aileron\n3,0.1,0.2\n", &surfaces, &trim).unwrap();
    t.command(2, dt, &mut u);
    assert_eq!(u, trim, "before the first row: trim");
    t.command(3, dt, &mut u);
    assert_eq!(u, [0.1, 0.2]);

    assert!(matches!(
        InputTable::from_csv_str("t,rudder\n0,0\n", &surfaces, &trim),
        Err(SimError::UnknownSurface { .. })
    ));
    let e = InputTable::from_csv_str("t,elevator\n0,0\n1,abc\n", &surfaces, &trim).unwrap_err();
    assert!(e.to_string().contains("line 3"), "{e}");
    let e = InputTable::from_csv_str("t,elevator\n1,0\n0,0\n", &surfaces, &trim).unwrap_err();
    assert!(e.to_string().contains("decreases"), "{e}");

    let dir = tmpdir("csvin");
    let path = dir.join("in.csv");
    std::fs::write(&path, "t,elevator\n0,0.03\n").unwrap();
    let mut p = plant();
    let table = InputTable::from_csv_path(&path, &p).unwrap();
    let sim = simulate(&mut p, Inputs::Table(&table), 10).unwrap();
    assert!(sim.rows.iter().all(|r| r.cmd == vec![0.03, 0.0]));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Writes a sample CSV + MCAP for external readers:
/// `AEROPLANT_SAMPLE_DIR=/tmp/x cargo test --test it -- --ignored write_sample`.
#[test]
#[ignore]
fn write_sample_recording() {
    let dir = PathBuf::from(std::env::var("AEROPLANT_SAMPLE_DIR").expect("AEROPLANT_SAMPLE_DIR"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut p = plant();
    let layout = RecordLayout::from_plant(&p, "sample");
    let gen = DoubletInputs::new(
        &p,
        &[Doublet { surface: "elevator".into(), amplitude_rad: 0.02, start_s: 0.1, width_s: 0.1 }],
    )
    .unwrap();
    let f = |k: u64, out: &mut [f64]| gen.command(k, out);
    let sim = simulate(&mut p, Inputs::Fn(&f), 1000).unwrap();
    write_rows(Some(&dir.join("sample.csv")), Some(&dir.join("sample.mcap")), &layout, &sim.rows).unwrap();
}
