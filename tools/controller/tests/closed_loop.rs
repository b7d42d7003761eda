//! The HIL doublet scenario in CI:
//!
//! * the committed `gains.toml` is what the design gives, and every closed loop it closes is
//!   stable (4×4 design models, full 12-state rigid model, rigid + actuators, aeroelastic with
//!   six elastic modes with and without actuators, and the discrete loops at the plant rate);
//! * the offline closed loop (same law, same `DiscretePlant`, no transports) is bounded,
//!   tracks the doublet, decays, and is deterministic;
//! * lockstep over zenoh and lockstep over iceoryx2 against an in-process daemon give the
//!   offline trajectories **bit for bit**, for the rigid and for the aeroelastic model. No
//!   tolerance is needed: both transports carry the f64 bytes unchanged, the plant step is the
//!   same fixed-order arithmetic on the same matrices (same artifact file, same plant config),
//!   and the law is a pure function of the received values and the integer step index;
//! * the same through seeded moderate Dryden turbulence (`hil_turbulence.toml`): the closed
//!   loop stays bounded and is bit for bit the same offline and over both transports.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

use aeroplant::daemon::{Daemon, RunArgs};
use aeroplant_controller::client::{fly, FlightOptions};
use aeroplant_controller::design::{self, Weights};
use aeroplant_controller::{offline, Gains, Trajectory};
use aeroplant_proto::client::{Iox2Options, Iox2Transport, ZenohOptions, ZenohTransport};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn case() -> PathBuf {
    root().join("config/cases/male-uav")
}

fn plant_config() -> PathBuf {
    root().join("tools/controller/hil_plant.toml")
}

/// fd.json and ae6.json, assembled once per test binary (as `aeroplant assemble` writes them).
fn artifacts() -> &'static (PathBuf, PathBuf) {
    static A: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    A.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("hil_doublet_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, args: &[&str]| {
            let p = dir.join(name);
            design::assemble(&case(), args).expect("assemble").write(&p).expect("write artifact");
            p
        };
        (
            write("fd.json", &["--scenario", "flight-dynamics"]),
            write("ae6.json", &["--scenario", "aeroelastic", "--elastic", "6"]),
        )
    })
}

fn steps(g: &Gains) -> u64 {
    (g.scenario.duration_s * g.scenario.rate_hz).round() as u64
}

fn offline_run(model: &Path) -> offline::OfflineRun {
    offline_run_with(model, &plant_config())
}

/// The HIL plant configuration flying through moderate Dryden turbulence (seeded).
fn turbulence_config() -> PathBuf {
    root().join("tools/controller/hil_turbulence.toml")
}

fn offline_run_with(model: &Path, config: &Path) -> offline::OfflineRun {
    let g = Gains::bundled();
    let (mut plant, cfg) = offline::build_plant(model, config).expect("plant");
    assert_eq!(cfg.rate_hz, g.scenario.rate_hz, "gains designed for the plant rate");
    let mut gust = cfg.gust_input(&plant).expect("gust input");
    offline::closed_loop_through(&mut plant, &g, &g.scenario.doublet, steps(&g), gust.as_mut())
        .expect("offline closed loop")
}

#[test]
fn gains_file_is_the_design() {
    let g = Gains::bundled();
    let d = design::design(&case(), &Weights::default(), g.scenario).expect("design");
    assert_eq!(d.gains, g, "tools/controller/gains.toml is stale: run design_gains");
    assert!(d.care_residual.iter().all(|&r| r < 1e-12), "CARE residuals {:?}", d.care_residual);
    // The mixer inverts the angular-acceleration effectiveness: B_rot M = I.
    let m = design::mixer_matrix(&g);
    let bm = &d.b_rot * &m;
    let eye = nalgebra::DMatrix::<f64>::identity(3, 3);
    assert!((bm - eye).amax() < 1e-12);
    // Symmetric pitch, antisymmetric roll and yaw deflections.
    let r = &g.mixer.matrix;
    assert_eq!(r[0][0], r[1][0]);
    assert_eq!(r[2][0], r[3][0]);
    assert_eq!(r[0][1], -r[1][1]);
    assert_eq!(r[2][2], -r[3][2]);
}

#[test]
fn closed_loop_roots_in_lhp() {
    let g = Gains::bundled();
    let d = design::design(&case(), &Weights::default(), g.scenario).expect("design");
    assert!(d.lon_4x4.stable() && d.lat_4x4.stable(), "4x4 loops: {:?} {:?}", d.lon_4x4.roots, d.lat_4x4.roots);
    let (fd, ae6) = artifacts();
    let cfg = aeroplant::config::load_config(&plant_config()).unwrap();
    for path in [fd, ae6] {
        let a = aeroplant::artifact::ModelArtifact::read(path).unwrap();
        let act = design::plant_actuators(&cfg, &a.model).unwrap();
        let loops = [
            design::model_loop("model", &a.model, &g).unwrap(),
            design::actuated_loop("model + actuators", &a.model, &act, &g).unwrap(),
        ];
        for l in &loops {
            assert_eq!(l.kinematic.len(), design::N_KINEMATIC);
            assert!(
                l.stable(),
                "{} {}: max Re {} (kinematic |λ| ≤ {:e})",
                path.display(),
                l.label,
                l.max_re,
                l.kinematic_max()
            );
        }
        let dl = design::discrete_loop("discrete", &a.model, &act, &g, cfg.dt_s()).unwrap();
        assert!(dl.stable(), "{}: discrete max |z| {}", path.display(), dl.max_abs_z);
    }
}

fn max_abs(t: &Trajectory, name: &str, from_s: f64) -> f64 {
    let v = t.output(name).unwrap();
    (0..t.len()).filter(|&i| t.time_s(i) >= from_s).fold(0.0f64, |m, i| m.max(v[i].abs()))
}

#[test]
fn offline_closed_loop_bounded_and_tracking() {
    let g = Gains::bundled();
    let a = g.scenario.doublet.amplitude_rad;
    let (fd, ae6) = artifacts();
    for path in [fd, ae6] {
        let run = offline_run(path);
        let t = &run.traj;
        assert_eq!(t.len() as u64, steps(&g));
        assert_eq!(run.saturated_steps, 0, "the doublet must stay linear (no actuator limit)");
        assert_eq!(run.clamped_commands, 0);
        let all_finite = t.values.iter().chain(&t.commands).flatten().all(|v| v.is_finite());
        assert!(all_finite);
        // Tracks: θ reaches the reference within 20 % by the end of the first half-doublet.
        let theta = t.output("theta").unwrap();
        let half = (0..t.len()).rev().find(|&i| t.time_s(i) < 2.5).unwrap();
        assert!((theta[half] - a).abs() < 0.2 * a, "{}: theta(2.5 s) = {}", path.display(), theta[half]);
        // Bounded: no more than 25 % overshoot.
        assert!(max_abs(t, "theta", 0.0) < 1.25 * a);
        // Decays: after the doublet (ends at 4 s), everything returns to trim.
        assert!(max_abs(t, "theta", 8.0) < 0.02 * a, "{}", path.display());
        assert!(max_abs(t, "q", 8.0) < 0.02 * a);
        assert!(max_abs(t, "w", 8.0) < 0.05);
        // Symmetric doublet: lateral responses stay at rounding level.
        for n in ["beta", "p", "r", "phi"] {
            assert!(max_abs(t, n, 0.0) < 1e-9, "{}: {n} = {}", path.display(), max_abs(t, n, 0.0));
        }
        // Deterministic.
        let again = offline_run(path);
        assert_eq!(again.traj.bitwise_mismatches(t), 0);
    }
}

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A fresh lockstep daemon on `model` with both transports, on a free port / unique prefix.
fn daemon(model: &Path, tag: &str, config: &Path) -> (Daemon, String, String, String) {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let pid = std::process::id();
    let plant_id = format!("hil-{tag}-{pid}-{n}");
    let prefix = format!("iox2hil{:x}{n}_", pid);
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let args = RunArgs {
        config: Some(config.to_path_buf()),
        model: Some(model.to_path_buf()),
        mode: Some("lockstep".into()),
        plant_id: Some(plant_id.clone()),
        zenoh_listen: vec![endpoint.clone()],
        iceoryx2: true,
        iox2_prefix: Some(prefix.clone()),
        status_hz: 20.0,
        control_timeout_ms: 5000,
        ..RunArgs::default()
    };
    (Daemon::start(&args).expect("daemon starts"), plant_id, endpoint, prefix)
}

fn flight_options() -> FlightOptions {
    FlightOptions { lockstep: Some(true), timeout: Duration::from_secs(10), ..FlightOptions::default() }
}

fn over_zenoh(model: &Path, tag: &str, config: &Path) -> Trajectory {
    let g = Gains::bundled();
    let (d, id, endpoint, _) = daemon(model, tag, config);
    let t = ZenohTransport::open(&id, &ZenohOptions::client(&endpoint)).expect("zenoh client");
    let f = fly(t, g.clone(), g.scenario.doublet, g.scenario.duration_s, &flight_options()).expect("fly over zenoh");
    assert!(f.lockstep);
    d.stop().expect("daemon stops");
    f.traj
}

fn over_iceoryx2(model: &Path, tag: &str, config: &Path) -> Trajectory {
    let g = Gains::bundled();
    let (d, id, _, prefix) = daemon(model, tag, config);
    let o = Iox2Options { prefix: Some(prefix), ..Iox2Options::default() };
    let t = Iox2Transport::open(&id, &o).expect("iceoryx2 client");
    let f = fly(t, g.clone(), g.scenario.doublet, g.scenario.duration_s, &flight_options()).expect("fly over iceoryx2");
    d.stop().expect("daemon stops");
    f.traj
}

fn assert_identical(what: &str, a: &Trajectory, b: &Trajectory) {
    assert_eq!(a.output_names, b.output_names, "{what}: output names");
    assert_eq!(a.surfaces, b.surfaces, "{what}: surfaces");
    assert_eq!(a.dt_ns, b.dt_ns, "{what}: dt");
    assert_eq!(a.len(), b.len(), "{what}: rows");
    let n = a.bitwise_mismatches(b);
    assert_eq!(n, 0, "{what}: {n} rows differ (max |diff| {:e})", a.max_abs_diff(b).unwrap_or(f64::NAN));
}

#[test]
fn lockstep_transports_match_offline_rigid() {
    let (fd, _) = artifacts();
    let off = offline_run(fd).traj;
    assert_identical("rigid, zenoh vs offline", &over_zenoh(fd, "fdz", &plant_config()), &off);
    assert_identical("rigid, iceoryx2 vs offline", &over_iceoryx2(fd, "fdi", &plant_config()), &off);
}

#[test]
fn lockstep_transports_match_offline_aeroelastic() {
    let (_, ae6) = artifacts();
    let off = offline_run(ae6).traj;
    assert_identical("aeroelastic, zenoh vs offline", &over_zenoh(ae6, "aez", &plant_config()), &off);
    assert_identical("aeroelastic, iceoryx2 vs offline", &over_iceoryx2(ae6, "aei", &plant_config()), &off);
}

/// The closed loop through moderate Dryden turbulence (seeded, in the plant config): bounded,
/// visibly disturbed, and bit for bit the same offline and in lockstep over both transports.
#[test]
fn closed_loop_through_turbulence_matches_offline_over_both_transports() {
    let (_, ae6) = artifacts();
    let cfg = turbulence_config();
    let off = offline_run_with(ae6, &cfg).traj;
    let calm = offline_run(ae6).traj;
    let a = Gains::bundled().scenario.doublet.amplitude_rad;
    let beta = max_abs(&off, "beta", 0.0);
    assert!(beta > 1e-4, "the lateral turbulence reaches the loop (|β| up to {beta})");
    assert!(max_abs(&off, "theta", 0.0) < 3.0 * a, "θ stays bounded");
    assert!(off.bitwise_mismatches(&calm) > 0);
    assert_identical("turbulence, zenoh vs offline", &over_zenoh(ae6, "tbz", &cfg), &off);
    assert_identical("turbulence, iceoryx2 vs offline", &over_iceoryx2(ae6, "tbi", &cfg), &off);
}

#[test]
fn trajectory_csv_roundtrip_is_exact() {
    let (fd, _) = artifacts();
    let t = offline_run(fd).traj;
    let back = Trajectory::from_csv(&t.to_csv()).unwrap();
    assert_eq!(back, t);
}
