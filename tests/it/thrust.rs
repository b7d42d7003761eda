//! The engine's input channel (`[thrust]`): the thrust enters the state space as the closed form
//! says (force along the thrust line, its moment about the c.g., rotated into the stability
//! axes), the trim throttle balances the trim drag at the case's and at every other condition,
//! the plant's throttle is a first-order lag about that trim, and the bundled airframes' trim
//! throttle is the case's.

use std::path::{Path, PathBuf};

use aeroplant::config::load_or_builtin;
use aeroplant::envelope::{Air, PointSpec};
use aeroplant::io::case::load_case;
use aeroplant::plant::actuator::{ActuatorDynamics, ActuatorLimits, ActuatorSpec};
use aeroplant::plant::{DiscretePlant, PlantOptions};
use aeroplant::spec::{self, ModelOptions};
use aeroplant::unified::assemble_flight_dynamics;

use crate::harness::root;

/// A Navion (derivatives only) at α0 = θ0 = 4° without α̇ derivatives, with an engine of
/// `max_n` lb whose thrust line passes `z_ft` below the c.g. along body x.
fn navion_with_engine(tag: &str, max_n: f64, z_ft: f64) -> PathBuf {
    let src = root().join("tests/fixtures/cases/navion");
    let dir = std::env::temp_dir().join(format!("aeroplant-thrust-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let manifest = std::fs::read_to_string(src.join("manifest.toml"))
        .unwrap()
        .replace("alpha0_deg = 0.0", "alpha0_deg = 4.0")
        .replace("theta0_deg = 0.0", "theta0_deg = 4.0");
    let manifest = format!(
        "{manifest}\n[thrust]\nmax_n = {max_n:?}\npoint_body_m = [0.0, 0.0, {z_ft}]\ndirection_body = [1.0, 0.0, 0.0]\nlag_s = 0.4\n"
    );
    std::fs::write(dir.join("manifest.toml"), manifest).unwrap();
    let derivs = std::fs::read_to_string(src.join("derivatives.toml"))
        .unwrap()
        .replace("Cm_alphadot = -4.36", "Cm_alphadot = 0.0");
    std::fs::write(dir.join("derivatives.toml"), derivs).unwrap();
    dir
}

#[test]
fn the_thrust_column_is_the_closed_form_force_and_moment_in_stability_axes() {
    let (t_max, z) = (800.0, 1.5);
    let dir = navion_with_engine("closed", t_max, z);
    let case = load_case(&dir).unwrap();
    let asm = assemble_flight_dynamics(&case).unwrap();
    let m = &asm.model;
    assert_eq!(m.surfaces, ["elevator", "aileron", "rudder", "throttle"]);
    let th = m.inputs.iter().position(|s| s.name == "delta:throttle").unwrap();
    assert_eq!(m.inputs[th].unit, "1");
    // With x = 0 the outputs move as ẏ = C B u: the rigid-body accelerations per unit throttle.
    let cb = &m.c * m.b.column(th);
    let (mass, iyy) = (85.404, 3000.0);
    let a0 = 4.0f64.to_radians();
    let want = [
        ("u", t_max * a0.cos() / mass),
        ("w", -t_max * a0.sin() / mass),
        ("q", z * t_max / iyy),
        ("theta", 0.0),
        ("beta", 0.0),
        ("p", 0.0),
        ("r", 0.0),
        ("phi", 0.0),
    ];
    for (name, v) in want {
        let i = m.output_index(name).unwrap();
        let tol = 1e-12 * (t_max / mass);
        assert!((cb[i] - v).abs() <= tol, "{name}: {} vs closed form {v}", cb[i]);
    }
    // The throttle's rate and acceleration inputs reach nothing.
    let nch = m.n_channels();
    for q in [1, 2] {
        assert!(m.b.column(q * nch + th).iter().all(|&x| x == 0.0), "no δ̇/δ̈ terms of the throttle");
    }
    // Trim throttle: T0 cos α0 = q S CD0 (level flight).
    let q_pa = 0.5 * 0.002377 * 176.0f64.powi(2);
    let trim = q_pa * 184.0 * 0.05 / (t_max * a0.cos());
    let t = m.thrust.expect("the model's engine");
    assert!((t.trim_throttle - trim).abs() <= 1e-14, "trim throttle {} vs {trim}", t.trim_throttle);
    assert_eq!((t.max_n, t.lag_s), (t_max, 0.4));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_plant_throttle_is_a_first_order_lag_about_the_trim_throttle() {
    let dir = navion_with_engine("lag", 800.0, 0.0);
    let case = load_case(&dir).unwrap();
    let model = assemble_flight_dynamics(&case).unwrap().model;
    let cfg = load_or_builtin(None, &Default::default()).unwrap();
    let dt = cfg.dt_s();
    let mut plant = cfg.build_plant(&model).unwrap();
    let th = plant.surfaces().iter().position(|s| s == "throttle").unwrap();
    let trim = model.thrust.unwrap().trim_throttle;
    let a = plant.actuators()[th];
    assert_eq!(a.trim, trim);
    assert_eq!((a.limits.min, a.limits.max), (0.0, 1.0));
    assert!(matches!(a.dynamics, ActuatorDynamics::FirstOrder { tau_s } if tau_s == 0.4));
    let out = plant.output_index("delta_throttle").unwrap();
    let mut cmd: Vec<f64> = plant.actuators().iter().map(|a| a.trim).collect();
    cmd[th] = trim + 0.1;
    let mut y = vec![0.0; plant.n_outputs()];
    for k in 1..=2000u32 {
        plant.step(&cmd, &mut y);
        let want = trim + 0.1 * (1.0 - (-(k as f64) * dt / 0.4).exp());
        assert!((y[out] - want).abs() < 1e-12, "step {k}: {} vs {want}", y[out]);
    }
    // Faster than the lag the throttle cannot go: the command is clamped to the range.
    cmd[th] = 2.0;
    for _ in 0..20_000 {
        plant.step(&cmd, &mut y);
    }
    assert!((y[out] - 1.0).abs() < 1e-12, "full throttle at the stop: {}", y[out]);
    // The surfaces keep their own actuators.
    assert!(matches!(plant.actuators()[0].dynamics, ActuatorDynamics::ThirdOrder { .. }));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_first_order_actuator_is_refused_on_a_surface_with_acceleration_terms() {
    // The male-uav surfaces have inertial (δ̈) and aerodynamic rate terms.
    let l = spec::load(&root().join("config/cases/male-uav")).unwrap();
    let opts = ModelOptions { scenario: Some("quasi-steady-aeroelastic".into()), ..Default::default() };
    let model = spec::build(&l, &opts.validate().unwrap()).unwrap().result.assembled.model;
    let cfg = load_or_builtin(None, &Default::default()).unwrap();
    let mut specs = cfg.actuator_specs(&model).unwrap();
    specs[0] = ActuatorSpec {
        dynamics: ActuatorDynamics::FirstOrder { tau_s: 0.1 },
        limits: ActuatorLimits { min: -0.3, max: 0.3, rate: 3.0 },
        trim: 0.0,
    };
    let Err(err) = DiscretePlant::new(&model, &specs, PlantOptions::new(cfg.dt_s())) else {
        panic!("a first-order actuator on aileron_L accepted")
    };
    let err = err.to_string();
    assert!(err.contains("aileron_L") && err.contains("first-order"), "{err}");
}

#[test]
fn the_trim_throttle_follows_the_condition_and_the_airframes_state_the_cases() {
    let l = spec::load(&root().join("config/cases/male-uav")).unwrap();
    let case = &l.case;
    let opts = ModelOptions { scenario: Some("flight-dynamics".into()), ..Default::default() };
    let built = spec::build(&l, &opts.validate().unwrap()).unwrap();
    let model = &built.result.assembled.model;
    assert_eq!(model.surfaces.last().map(String::as_str), Some("throttle"));
    let d = case.derivatives.as_ref().unwrap();
    let t = case.thrust.as_ref().unwrap();
    let fc = &case.flight;
    let trim_case = fc.q() * case.reference.s.unwrap() * d.cd0 / (t.max_n * fc.alpha0_rad.cos());
    let trim = model.thrust.unwrap().trim_throttle;
    assert!((trim - trim_case).abs() < 1e-14, "{trim} vs {trim_case}");
    // At another condition: the family's trim law and the model assembled there agree, and the
    // throttle rises with the drag of the faster, lower-CL flight.
    let at = PointSpec { v_m_s: 65.0, air: Air::AltitudeM(0.0) }.resolve(fc).unwrap();
    let point = built.family.at(&at).unwrap();
    let trim_65 = point.assembled.model.thrust.unwrap().trim_throttle;
    let law = built.family.trim.at(at.q_pa);
    assert_eq!(law.delta_rad.len(), model.surfaces.len(), "one trim entry per channel");
    let via_law = trim + law.delta_rad.last().unwrap();
    assert!((trim_65 - via_law).abs() < 1e-12, "{trim_65} vs {via_law}");
    let q65 = at.q_pa;
    let cd0_65 = point.trim.cd0;
    let closed = q65 * case.reference.s.unwrap() * cd0_65 / (t.max_n * point.trim.alpha0_rad.cos());
    assert!((trim_65 - closed).abs() < 1e-12, "{trim_65} vs {closed}");
    assert!(trim_65 > trim, "more throttle at 65 m/s ({trim_65}) than at 50 m/s ({trim})");
    // The autopilot airframes trim the engine where the case does (2 decimals / percent).
    let px4 = std::fs::read_to_string(root().join("config/sitl/male-uav.px4-params")).unwrap();
    let fw: f64 = px4
        .lines()
        .find_map(|l| l.strip_prefix("param set-default FW_THR_TRIM "))
        .and_then(|v| v.trim().parse().ok())
        .expect("FW_THR_TRIM");
    assert!((fw - trim).abs() <= 0.005, "FW_THR_TRIM {fw} vs the case's {trim:.4}");
    let ap = std::fs::read_to_string(root().join("config/sitl/male-uav.ardupilot.parm")).unwrap();
    let pct: f64 = ap
        .lines()
        .find_map(|l| l.strip_prefix("TRIM_THROTTLE "))
        .and_then(|v| v.trim().parse().ok())
        .expect("TRIM_THROTTLE");
    assert!((pct - 100.0 * trim).abs() <= 0.5, "TRIM_THROTTLE {pct} vs the case's {:.2} %", 100.0 * trim);
}

#[test]
fn a_bad_engine_is_one_line_naming_the_key() {
    let cases: [(&str, &str, &str); 5] = [
        ("max_n = 0.0", "max_n = 800.0", "max_n"),
        ("lag_s = -1.0", "lag_s = 0.4", "lag_s"),
        ("direction_body = [0.0, 0.0, 0.0]", "direction_body = [1.0, 0.0, 0.0]", "direction_body"),
        ("max_n = 100.0", "max_n = 800.0", "trim throttle"),
        ("shape = \"engine\"\nmax_n = 800.0", "max_n = 800.0", "shape"),
    ];
    for (bad, good, key) in cases {
        let dir = navion_with_engine(&format!("bad-{}", key.replace(' ', "_")), 800.0, 0.0);
        let p: &Path = &dir.join("manifest.toml");
        let text = std::fs::read_to_string(p).unwrap().replace(good, bad);
        std::fs::write(p, text).unwrap();
        let err = load_case(&dir).err().unwrap_or_else(|| panic!("{bad}: accepted")).to_string();
        assert!(!err.contains('\n') && err.contains("manifest.toml") && err.contains(key), "{bad}: {err}");
        let _ = std::fs::remove_dir_all(dir);
    }
}
