//! A plant whose flight condition moves: the plant at a condition is the plant `assemble --at`
//! gives there (bit for bit), lockstep, batch and offline runs of one schedule give the same
//! bits, nothing published jumps at a model update, bad moves are refused with a reason, and
//! the flutter crossing of the envelope model matches p-k.

use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use aeroplant::envelope::schedule::ScheduleAir;
use aeroplant::envelope::{Air, PointSpec, Schedule};
use aeroplant::plant::{ActuatorSpec, DiscretePlant, PlantOptions};
use aeroplant::runtime::envelope::{for_family, EnvelopeRt};
use aeroplant::runtime::io::{loopback, NoControl};
use aeroplant::runtime::simulate::simulate_flying;
use aeroplant::runtime::{
    ControlOp, ControlRequest, IncomingCommand, Inputs, Io, MockClock, Mode, RunEnd, Runtime, RuntimeSettings,
};
use aeroplant::spec::{self, ModelOptions};

use crate::harness::root;

const DT: f64 = 2e-3;

struct Setup {
    loaded: spec::Loaded,
    built: spec::Built,
}

fn setup() -> Setup {
    let loaded = spec::load(&root().join("config/cases/male-uav")).unwrap();
    let opts = ModelOptions { scenario: Some("aeroelastic".into()), elastic: Some("2".into()), ..Default::default() };
    let built = spec::build(&loaded, &opts.validate().unwrap()).unwrap();
    Setup { loaded, built }
}

/// The built-in actuators of `model`'s channels (the surfaces' default, the engine's lag).
fn acts(model: &aeroplant::statespace::ContinuousModel) -> Vec<ActuatorSpec> {
    aeroplant::config::load_or_builtin(None, &Default::default()).unwrap().actuator_specs(model).unwrap()
}

fn plant(s: &Setup) -> DiscretePlant {
    let model = &s.built.result.assembled.model;
    DiscretePlant::new(model, &acts(model), PlantOptions::new(DT)).unwrap()
}

/// 0.2 s at the case's condition, then a ramp to 53 m/s and 300 m in one second.
fn schedule() -> Schedule {
    Schedule::new("test", vec![0.0, 0.2, 1.2], vec![50.0, 50.0, 53.0], ScheduleAir::AltitudeM(vec![0.0, 0.0, 300.0]))
        .unwrap()
}

fn envelope(s: &Setup, p: &DiscretePlant, threaded: bool) -> EnvelopeRt {
    for_family(Some(&s.built.family), &s.built.result.assembled.model, p, Some(&schedule()), threaded).unwrap().unwrap()
}

const STEPS: u64 = 800;

#[test]
fn the_scheduled_plant_at_a_condition_is_the_plant_assembled_there() {
    let s = setup();
    let mut p = plant(&s);
    let mut env = envelope(&s, &p, false);
    let sim = simulate_flying(&mut p, Inputs::Rows(&[]), STEPS, None, Some(&mut env)).unwrap();
    assert_eq!(sim.rows.len(), STEPS as usize);
    let st = env.status();
    assert!(st.model_updates >= 6, "{} updates", st.model_updates);
    assert_eq!((st.model_v_m_s, st.v_m_s), (53.0, 53.0));
    // `assemble --at` at the end point, with the trim deflections on the actuators.
    let opts = ModelOptions {
        scenario: Some("aeroelastic".into()),
        elastic: Some("2".into()),
        at: Some("V=53,altitude=300".into()),
        ..Default::default()
    };
    let at = spec::build(&s.loaded, &opts.validate().unwrap()).unwrap();
    let trim = &at.at.as_ref().unwrap().trim;
    let mut a = acts(&s.built.result.assembled.model);
    for (x, d) in a.iter_mut().zip(&trim.delta_rad) {
        x.trim += d;
    }
    let reference = DiscretePlant::new(&at.result.assembled.model, &a, PlantOptions::new(DT)).unwrap();
    assert_eq!(p.phi(), reference.phi(), "Φ");
    assert_eq!(p.gamma(), reference.gamma(), "Γ");
    assert_eq!(p.combined().c, reference.combined().c, "C");
    assert_eq!(p.combined().d, reference.combined().d, "D");
    assert_eq!(p.trim_command(), reference.trim_command(), "trim deflections");
    assert!(trim.delta_rad[2] != 0.0, "the ruddervators re-trim");
}

fn bits(y: &[f64]) -> Vec<u64> {
    y.iter().map(|v| v.to_bits()).collect()
}

/// Batch and lockstep through the runtime, and offline: the same schedule, the same bits.
#[test]
fn lockstep_batch_and_offline_fly_a_schedule_bit_identically() {
    let s = setup();
    let mut p = plant(&s);
    let mut env = envelope(&s, &p, false);
    let offline = simulate_flying(&mut p, Inputs::Rows(&[]), STEPS, None, Some(&mut env)).unwrap();
    let offline_updates = env.status().model_updates;

    // batch
    let p = plant(&s);
    let env = envelope(&s, &p, false);
    let mut rt =
        Runtime::new(p, RuntimeSettings { mode: Mode::Batch, ..Default::default() }, MockClock::new(0)).unwrap();
    rt.set_envelope_rt(env);
    let (_ctx, mut crx) = loopback::commands(4);
    let (mut stx, mut srx) = loopback::states(4096);
    let stop = AtomicBool::new(false);
    let rep = rt.run(&mut Io { commands: &mut crx, states: &mut stx, control: &mut NoControl }, &stop, Some(STEPS));
    assert_eq!(rep.end, RunEnd::Limit);
    let mut batch = Vec::new();
    while let Some(st) = srx.recv() {
        if st.step_index > 0 {
            batch.push(st);
        }
    }
    assert_eq!(batch.len(), STEPS as usize);
    for (row, st) in offline.rows.iter().zip(&batch) {
        assert_eq!(row.step_index, st.step_index);
        assert_eq!(bits(&row.y), bits(st.values()), "batch vs offline at step {}", st.step_index);
    }

    // lockstep: a controller answering every state with the trim command of that step (what the
    // offline run held: its inputs follow the moving trim)
    let p = plant(&s);
    let env = envelope(&s, &p, false);
    let mut rt =
        Runtime::new(p, RuntimeSettings { mode: Mode::Lockstep, ..Default::default() }, MockClock::new(0)).unwrap();
    rt.set_envelope_rt(env);
    let (mut ctx, mut crx) = loopback::commands(8);
    let (mut stx, mut srx) = loopback::states(64);
    let stop = Arc::new(AtomicBool::new(false));
    let st2 = stop.clone();
    let h = std::thread::spawn(move || {
        let r = rt.run(&mut Io { commands: &mut crx, states: &mut stx, control: &mut NoControl }, &st2, Some(STEPS));
        (r, rt)
    });
    let mut expect = 0u64;
    let mut lock = Vec::new();
    while expect <= STEPS {
        let Some(st) = srx.recv() else {
            std::thread::yield_now();
            continue;
        };
        if st.step_index < expect {
            continue;
        }
        assert_eq!(st.step_index, expect);
        if expect > 0 {
            lock.push(st);
        }
        if expect == STEPS {
            break;
        }
        ctx.send(IncomingCommand::new(expect, expect + 1, 0, &offline.rows[expect as usize].cmd));
        expect += 1;
    }
    let (rep, rt) = h.join().unwrap();
    assert_eq!(rep.end, RunEnd::Limit);
    assert_eq!(rt.envelope().unwrap().status().model_updates, offline_updates);
    assert!(offline.rows.last().unwrap().cmd != offline.rows[0].cmd, "the commands followed the trim");
    for (row, st) in offline.rows.iter().zip(&lock) {
        assert_eq!(bits(&row.y), bits(st.values()), "lockstep vs offline at step {}", st.step_index);
    }
}

/// At a model update the published perturbations and totals move no more than one step of the
/// dynamics moves them elsewhere: the largest change over an update step is within 1.5 times
/// the largest change over the other steps of the ramp (measured: at most 1.02).
#[test]
fn nothing_published_jumps_at_a_model_update() {
    let s = setup();
    let mut p = plant(&s);
    let mut env = envelope(&s, &p, false);
    let names = ["u", "w", "q", "theta", "eta_1", "total_V_m_s", "total_alpha_rad", "total_theta_rad"];
    let idx: Vec<usize> = names.iter().map(|n| p.output_index(n).unwrap()).collect();
    let trim = p.trim_command().to_vec();
    let mut y = vec![0.0; p.n_outputs()];
    let mut prev = p.outputs().to_vec();
    let mut at_swap = vec![0.0f64; names.len()];
    let mut elsewhere = vec![0.0f64; names.len()];
    let mut swaps = 0;
    for k in 0..STEPS {
        let before = env.status().model_updates;
        env.before_step(k as f64 * DT, DT, &mut p, None, &|| 0);
        let swapped = env.status().model_updates != before;
        p.step(&trim, &mut y);
        // the ramp only (t ≥ 0.2 s), where the trim moves every step
        if k as f64 * DT >= 0.2 + DT {
            let m = if swapped { &mut at_swap } else { &mut elsewhere };
            for (j, &i) in idx.iter().enumerate() {
                m[j] = m[j].max((y[i] - prev[i]).abs());
            }
            swaps += swapped as usize;
        }
        prev.copy_from_slice(&y);
    }
    assert!(swaps >= 5, "{swaps} updates on the ramp");
    for (j, n) in names.iter().enumerate() {
        let ratio = at_swap[j] / elsewhere[j];
        eprintln!("{n}: max change at updates {:.3e}, elsewhere {:.3e} (ratio {ratio:.3})", at_swap[j], elsewhere[j]);
        assert!(ratio <= 1.5, "{n} jumps at a model update: {:.3e} vs {:.3e}", at_swap[j], elsewhere[j]);
    }
}

/// Bad moves are refused with a reason naming the field, and leave the plant as it is; a plant
/// without a model family refuses to move at all.
#[test]
fn bad_flight_condition_requests_are_refused_with_a_reason() {
    let s = setup();
    let p = plant(&s);
    let env = envelope(&s, &p, false);
    let mut rt =
        Runtime::new(p, RuntimeSettings { mode: Mode::Batch, ..Default::default() }, MockClock::new(0)).unwrap();
    rt.set_envelope_rt(env);
    let op = |v: f64, h: Option<f64>, rho: Option<f64>, rate: Option<f64>| ControlOp::SetFlightCondition {
        v_m_s: v,
        altitude_m: h,
        rho_kg_m3: rho,
        rate_v_m_s2: rate,
        rate_altitude_m_s: None,
        rate_rho_rel_s: None,
    };
    for (o, why) in [
        (op(-3.0, None, None, None), "V: -3 is not finite and > 0"),
        (op(f64::NAN, None, None, None), "V: NaN is not finite and > 0"),
        (op(55.0, None, Some(0.0), None), "rho: 0 is not finite and > 0"),
        (op(55.0, Some(25_000.0), None, None), "altitude: 25000 m is outside the ISA's range"),
        (op(55.0, Some(100.0), Some(1.1), None), "give altitude_m or rho_kg_m3, not both"),
        (op(55.0, None, None, Some(0.0)), "rate_V_m_s2: 0 is not finite and > 0"),
    ] {
        let (reply, _) = rt.apply_control(&ControlRequest { id: 7, op: o }, 0);
        assert!(!reply.accepted, "{o:?} accepted");
        assert!(reply.reason.as_str().contains(why), "{o:?}: {}", reply.reason.as_str());
        assert!(reply.reason.as_str().starts_with("set_flight_condition: "));
    }
    let (ok, _) = rt.apply_control(&ControlRequest { id: 8, op: op(52.0, None, None, Some(4.0)) }, 0);
    assert!(ok.accepted, "{}", ok.reason.as_str());
    let stop = AtomicBool::new(false);
    let (_c, mut crx) = loopback::commands(4);
    let (mut stx, _srx) = loopback::states(4096);
    rt.run(&mut Io { commands: &mut crx, states: &mut stx, control: &mut NoControl }, &stop, Some(600));
    let st = rt.envelope().unwrap().status();
    assert_eq!((st.v_m_s, st.model_v_m_s), (52.0, 52.0), "2 m/s at 4 m/s² in 0.5 s, then held");
    assert_eq!(st.rho_kg_m3, s.loaded.case.flight.rho, "the case's density");
    assert!(!st.moving);
    assert_eq!(st.model_updates, 4, "at 50.5, 51, 51.5 and 52, none after");

    // no family: refused
    let mut bare =
        Runtime::new(plant(&s), RuntimeSettings { mode: Mode::Batch, ..Default::default() }, MockClock::new(0))
            .unwrap();
    let (r, _) = bare.apply_control(&ControlRequest { id: 9, op: op(52.0, None, None, None) }, 0);
    assert!(!r.accepted && r.reason.as_str().contains("no model family"), "{}", r.reason.as_str());
}

/// A free-running plant builds its models on a worker thread and takes them over at a step
/// boundary: driven tick by tick here (MockClock), the updates arrive and the plant ends at
/// the schedule's end point with the model assembled there.
#[test]
fn free_running_takes_models_from_the_worker() {
    let s = setup();
    let p = plant(&s);
    let env = envelope(&s, &p, true);
    let mut rt =
        Runtime::new(p, RuntimeSettings { mode: Mode::FreeRunning, ..Default::default() }, MockClock::new(0)).unwrap();
    rt.set_envelope_rt(env);
    let (_c, mut crx) = loopback::commands(4);
    let (mut stx, _srx) = loopback::states(64);
    let mut io = Io { commands: &mut crx, states: &mut stx, control: &mut NoControl };
    let mut k = 0u64;
    let t0 = std::time::Instant::now();
    while k < STEPS || rt.envelope().unwrap().status().model_v_m_s != 53.0 {
        let tick = aeroplant::runtime::pacer::Tick {
            index: k,
            deadline_ns: k * 2_000_000,
            wake_ns: k * 2_000_000,
            lateness_ns: 0,
            missed: 0,
            skipped: 0,
            host_stall: false,
        };
        rt.free_tick(&mut io, &tick);
        k += 1;
        if k.is_multiple_of(50) {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(t0.elapsed().as_secs() < 120, "the worker never delivered the end point");
    }
    let st = rt.envelope().unwrap().status();
    assert!(st.model_updates >= 2, "{} updates", st.model_updates);
    assert!(st.last_update_ns > 0);
    assert_eq!(st.v_m_s, 53.0);
}

fn pk_flutter_speed() -> f64 {
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant"))
        .args(["flutter", root().join("config/cases/male-uav").to_str().unwrap()])
        .args(["--speeds", "60:90:61", "--method", "pk", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["crossings"].as_array().unwrap().iter().find(|c| c["kind"] == "flutter").expect("a flutter crossing")["speed"]
        .as_f64()
        .unwrap()
}

/// The 13-mode case: the least-damped elastic root of the model at V (the family's, as
/// `analyze --at` and a moving plant use it) crosses zero within 0.5 % of p-k on the tables.
#[test]
fn the_envelope_model_flutters_where_pk_says() {
    let loaded = spec::load(&root().join("config/cases/male-uav")).unwrap();
    let opts = ModelOptions { scenario: Some("aeroelastic".into()), ..Default::default() };
    let built = spec::build(&loaded, &opts.validate().unwrap()).unwrap();
    let growth = |v: f64| {
        let c = PointSpec { v_m_s: v, air: Air::Case }.resolve(&loaded.case.flight).unwrap();
        let at = built.family.at(&c).unwrap();
        aeroplant::envelope::driver::least_damped(&at.assembled).unwrap().1
    };
    let (mut lo, mut hi) = (60.0, 90.0);
    assert!(growth(lo) < 0.0 && growth(hi) > 0.0);
    while hi - lo > 0.01 {
        let mid = 0.5 * (lo + hi);
        if growth(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let ss = 0.5 * (lo + hi);
    let pk = pk_flutter_speed();
    eprintln!("envelope model: flutter at {ss:.3} m/s; p-k {pk:.3} m/s ({:.3} %)", 100.0 * (ss - pk) / pk);
    assert!((ss - pk).abs() / pk < 0.005, "{ss} vs {pk}");

    // The stability policy along the way: past the crossing the model is refused, naming the
    // root, unless allow_unstable; then taking it over warns once for that root.
    let model = &built.result.assembled.model;
    let plant = DiscretePlant::new(model, &acts(model), PlantOptions::new(DT)).unwrap();
    let start = aeroplant::envelope::driver::start_condition(model);
    let mut driver = aeroplant::envelope::EnvelopeDriver::new(Arc::new(built.family.clone()), &plant, start).unwrap();
    let past = |v: f64| PointSpec { v_m_s: v, air: Air::Case }.resolve(&loaded.case.flight).unwrap();
    let e = driver.builder.build(&past(ss + 1.0), &start, None).unwrap_err();
    assert!(e.contains("elastic:") && e.contains("allow_unstable"), "{e}");
    driver.builder.opts.allow_unstable = true;
    let mut crossed = 0;
    for v in [ss + 1.0, ss + 1.5] {
        let mut u = driver.builder.build(&past(v), driver.model_condition(), None).unwrap();
        driver.taken_over(&mut u);
        crossed +=
            driver.take_new_warnings().iter().filter(|w| w.contains("now open-loop unstable in elastic:")).count();
    }
    assert_eq!(crossed, 1, "one warning on crossing, not one per model");
}

/// Turbulence and a discrete gust along a schedule: the turbulence is retuned at every model
/// update (the filters of the new V, and of the new height for MIL-F-8785C intensities by
/// altitude) and a seeded run stays bit-identical; the gust is met over its length in distance.
#[test]
fn turbulence_and_gusts_follow_the_condition_and_stay_seeded() {
    use aeroplant::disturbance::milspec::milspec_turbulence;
    use aeroplant::disturbance::{DisturbanceConfig, TurbulenceLevel, TurbulenceModel};
    use aeroplant::plant::GustInput;
    let s = setup();
    let cfg: DisturbanceConfig = toml::from_str(
        "[turbulence]\nmodel = \"dryden\"\nlevel = \"moderate\"\naltitude_m = 300\nseed = 3\n\
         [[gust]]\nkind = \"1-cos\"\ngradient_m = 20\namplitude_m_s = 1.5\nstart_s = 0.6\n",
    )
    .unwrap();
    let run = || {
        let mut p = plant(&s);
        let mut env = envelope(&s, &p, false);
        let d = cfg.build(p.combined().airspeed_m_s, DT).unwrap();
        let mut g = GustInput::new(d, p.gusts(), DT).unwrap();
        let sim = simulate_flying(&mut p, Inputs::Rows(&[]), STEPS, Some(&mut g), Some(&mut env)).unwrap();
        (sim, g, env.status())
    };
    let (a, g, st) = run();
    let (b, _, _) = run();
    assert_eq!(a, b, "a seeded run through a schedule is bit-identical");
    assert!(st.model_updates >= 6, "{} updates", st.model_updates);
    let spec = g.turbulence_tuner().unwrap().spec;
    assert_eq!(spec.airspeed_m_s, 53.0, "the filters are those of the model's V");
    let there = milspec_turbulence(TurbulenceModel::Dryden, TurbulenceLevel::Moderate, 600.0).unwrap();
    // The start's height is the ISA altitude of the case's density (0 m to rounding).
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b;
    for (a, b) in [
        (spec.sigma_m_s.u, there.sigma_m_s.u),
        (spec.sigma_m_s.w, there.sigma_m_s.w),
        (spec.scale_length_m.u, there.scale_length_m.u),
        (spec.scale_length_m.w, there.scale_length_m.w),
    ] {
        assert!(near(a, b), "σ and L at 300 m above the start height: {a} vs {b}");
    }
    let start = milspec_turbulence(TurbulenceModel::Dryden, TurbulenceLevel::Moderate, 300.0).unwrap();
    assert!(!near(start.scale_length_m.w, there.scale_length_m.w), "the height matters here");
    // The gust angle output moved: turbulence and the gust reach the plant.
    let wg = a.rows[0].y.len() - 2;
    assert!(a.rows.iter().map(|r| r.y[wg].abs()).fold(0.0, f64::max) > 1e-3);
}

/// The same schedule, through seeded turbulence, over zenoh and over iceoryx2 (one lockstep
/// daemon, a reset before each run: the start condition's model comes back) and offline
/// (`aeroplant simulate` of the daemon's artifact with the same config): the daemon's recording
/// of both runs and the offline recording are the same text (shortest round-trip floats, so
/// the same bits).
#[test]
fn a_schedule_records_the_same_bits_over_zenoh_iceoryx2_and_offline() {
    use crate::harness::{
        daemon, daemon_args, fixture, iox2_client, remove_global_mgmt, stop_daemon, zenoh_client, Names,
    };
    use aeroplant_proto::client::{PlantClient, Transport};
    use aeroplant_proto::Control;
    use std::time::Duration;
    const N: u64 = 400;
    let n = Names::new("env_rec");
    let dir = std::env::temp_dir().join(format!("aeroplant-it-{}", n.plant_id));
    std::fs::create_dir_all(&dir).unwrap();
    let flight = "\n[schedule]\nt_s = [0.0, 0.05, 0.35]\nV_m_s = [50.0, 50.0, 52.0]\naltitude_m = [0.0, 0.0, 150.0]\n\
                  \n[turbulence]\nmodel = \"dryden\"\nlevel = \"moderate\"\naltitude_m = 300\nseed = 5\n";
    let base = std::fs::read_to_string(fixture("plant.toml")).unwrap() + flight;
    let (daemon_cfg, offline_cfg) = (dir.join("daemon.toml"), dir.join("offline.toml"));
    let recording = dir.join("daemon.csv");
    std::fs::write(&daemon_cfg, format!("{base}\n[recording]\ncsv = {:?}\n", recording.to_str().unwrap())).unwrap();
    std::fs::write(&offline_cfg, &base).unwrap();
    let mut args = daemon_args(&n, "lockstep");
    args[1] = daemon_cfg.to_str().unwrap().to_string();
    let mut d = daemon(&n.plant_id, &args, Duration::from_secs(600));
    let ready = d.wait_line("aeroplant: ready", Duration::from_secs(300));
    let model = ready.rsplit_once(" model=").expect("model= in the ready line").1.trim().to_string();
    fn run<T: Transport>(c: &mut PlantClient<T>) {
        c.reset_and_wait().expect("reset");
        let r = c.control(&Control::Step { steps: N }).expect("step");
        assert!(r.ok, "{}", r.reason);
        c.wait_state(|s| s.step_index == N, Duration::from_secs(120)).expect("the last step's state");
    }
    run(&mut zenoh_client(&n));
    run(&mut iox2_client(&n));
    let _ = stop_daemon(d, libc::SIGINT);
    remove_global_mgmt(&n.prefix);

    let offline = dir.join("offline.csv");
    let model_path = if std::path::Path::new(&model).is_absolute() { model.into() } else { root().join(&model) };
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant"))
        .args(["simulate", model_path.to_str().unwrap(), "--config", offline_cfg.to_str().unwrap()])
        .args(["--duration", &format!("{}", N as f64 * 1e-3), "-o", offline.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "simulate: {}", String::from_utf8_lossy(&out.stderr));

    // The daemon's rows by epoch (a step index that does not increase starts one).
    let text = std::fs::read_to_string(&recording).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let mut epochs: Vec<Vec<&str>> = Vec::new();
    let mut last: Option<u64> = None;
    for l in lines {
        let step: u64 = l.split(',').next().unwrap().parse().unwrap();
        if last.is_none_or(|p| step <= p) {
            epochs.push(Vec::new());
        }
        last = Some(step);
        epochs.last_mut().unwrap().push(l);
    }
    let sim_text = std::fs::read_to_string(&offline).unwrap();
    let mut sim_lines = sim_text.lines();
    assert_eq!(sim_lines.next().unwrap(), header, "the same columns");
    let sim: Vec<&str> = sim_lines.collect();
    let full: Vec<&Vec<&str>> = epochs.iter().filter(|e| e.len() as u64 >= N).collect();
    assert_eq!(full.len(), 2, "one full run over each transport ({} epochs)", epochs.len());
    for (name, e) in ["zenoh", "iceoryx2"].iter().zip(&full) {
        let first_step = |l: &str| l.split(',').next().unwrap().parse::<u64>().unwrap();
        let offset = sim.iter().position(|l| first_step(l) == first_step(e[0])).expect("a common step");
        let common = (sim.len() - offset).min(e.len());
        assert!(common as u64 >= N, "{common} common rows");
        for k in 0..common {
            assert_eq!(e[k], sim[offset + k], "{name} run vs offline, row {k}");
        }
    }
    // The schedule moved the plant: the total airspeed at the end is the schedule's.
    let v_col = header.split(',').position(|h| h.starts_with("total_V_m_s ")).expect("a V total column");
    let v_end: f64 = sim.last().unwrap().split(',').nth(v_col).unwrap().parse().unwrap();
    assert!((v_end - 52.0).abs() < 0.5, "V at the end {v_end}");
    let _ = std::fs::remove_dir_all(&dir);
}
