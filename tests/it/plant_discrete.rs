//! Discretisation, combination, actuator responses, limits, divergence guard, initial
//! conditions.

use aeroplant::plant::actuator::ActuatorClamp;
use aeroplant::plant::synthetic::{model_from_matrices, synthetic_aircraft};
use aeroplant::plant::{
    combine, zoh, ActuatorDynamics, ActuatorLimits, ActuatorSpec, DiscretePlant, IcError, PlantError, PlantOptions,
    StepOutcome,
};
use nalgebra::{dmatrix, DMatrix, DVector};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn no_limits(dynamics: ActuatorDynamics) -> ActuatorSpec {
    ActuatorSpec { dynamics, limits: ActuatorLimits { min: -1e3, max: 1e3, rate: 1e6 }, trim: 0.0 }
}

#[test]
fn zoh_scalar_matches_closed_form() {
    let (a, b, dt) = (-2.0, 3.0, 0.1);
    let (phi, gam) = zoh(&dmatrix![a], &dmatrix![b], dt);
    let e = (a * dt).exp();
    assert!(rel(phi[(0, 0)], e) < 1e-15, "{} vs {e}", phi[(0, 0)]);
    let g = (e - 1.0) / a * b;
    assert!(rel(gam[(0, 0)], g) < 1e-14, "{} vs {g}", gam[(0, 0)]);
}

#[test]
fn zoh_2x2_oscillator_and_triangular_match_closed_form() {
    // Undamped oscillator: expm([[0,1],[-w²,0]] t) = [[c, s/w], [-w s, c]].
    let (w, dt) = (7.0f64, 0.013);
    let a = dmatrix![0.0, 1.0; -w * w, 0.0];
    let b = dmatrix![0.0; 1.0];
    let (phi, gam) = zoh(&a, &b, dt);
    let (c, s) = ((w * dt).cos(), (w * dt).sin());
    let phi_ref = dmatrix![c, s / w; -w * s, c];
    let gam_ref = dmatrix![(1.0 - c) / (w * w); s / w];
    assert!((&phi - &phi_ref).norm() / phi_ref.norm() < 1e-14);
    assert!((&gam - &gam_ref).norm() / gam_ref.norm() < 1e-13);

    // Upper triangular with distinct roots: expm([[l1, 1],[0, l2]] t).
    let (l1, l2, dt) = (-1.0f64, -2.0f64, 0.5);
    let a = dmatrix![l1, 1.0; 0.0, l2];
    let (phi, _) = zoh(&a, &dmatrix![1.0; 0.0], dt);
    let (e1, e2) = ((l1 * dt).exp(), (l2 * dt).exp());
    let phi_ref = dmatrix![e1, (e1 - e2) / (l1 - l2); 0.0, e2];
    assert!((&phi - &phi_ref).norm() / phi_ref.norm() < 1e-15);
}

/// RK4 with the input held, many substeps.
fn rk4_hold(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    x: &DVector<f64>,
    u: &DVector<f64>,
    dt: f64,
    sub: usize,
) -> DVector<f64> {
    let h = dt / sub as f64;
    let bu = b * u;
    let f = |x: &DVector<f64>| a * x + &bu;
    let mut x = x.clone();
    for _ in 0..sub {
        let k1 = f(&x);
        let k2 = f(&(&x + &k1 * (h / 2.0)));
        let k3 = f(&(&x + &k2 * (h / 2.0)));
        let k4 = f(&(&x + &k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

#[test]
fn discrete_matches_continuous_integration_at_small_dt() {
    let syn = synthetic_aircraft(3, 2, &["elevator", "aileron"], 7);
    let specs = vec![no_limits(ActuatorDynamics::default()); 2];
    let sys = combine(&syn.model, &specs).unwrap();
    let dt = 1e-3;
    let mut plant = DiscretePlant::new(&syn.model, &specs, PlantOptions::new(dt)).unwrap();
    let mut y = vec![0.0; plant.n_outputs()];
    let mut x = DVector::<f64>::zeros(sys.n_states());
    for k in 0..400 {
        let u = [0.01 * ((k / 100) as f64).sin(), -0.005];
        plant.step(&u, &mut y);
        x = rk4_hold(&sys.a, &sys.b, &x, &DVector::from_column_slice(&u), dt, 20);
    }
    let xp = DVector::from_column_slice(plant.state());
    let err = (&xp - &x).norm() / x.norm();
    assert!(err < 1e-9, "discrete vs RK4: relative error {err:e}");
    // Outputs: y = C x + D u.
    let yc = &sys.c * &x + &sys.d * DVector::from_column_slice(&[0.01 * 3f64.sin(), -0.005]);
    let totals = sys.total_rows.expect("a model with the rigid-body outputs has totals");
    for i in 0..totals.first_row {
        assert!((y[i] - yc[i]).abs() <= 1e-9 * yc.amax().max(1e-12), "output {i}");
    }
    // The totals: trim plus perturbation, V + u, α0 + w/V, θ0 + θ.
    let [iu, iw, it] = totals.sources;
    let [v, a0, t0] = totals.trim;
    let r0 = totals.first_row;
    assert_eq!(y.len(), r0 + 3);
    assert_eq!(y[r0], v + y[iu]);
    assert_eq!(y[r0 + 1], a0 + y[iw] / v);
    assert_eq!(y[r0 + 2], t0 + y[it]);
    assert_eq!((v, a0, t0), (syn.model.trim.v_m_s, syn.model.trim.alpha0_rad, syn.model.trim.theta0_rad));
}

#[test]
fn spectral_radius_matches_construction_and_unstable_is_refused() {
    let syn = synthetic_aircraft(4, 3, &["elevator"], 3);
    let dt = 2e-3;
    let specs = vec![ActuatorSpec::default()];
    let plant = DiscretePlant::new(&syn.model, &specs, PlantOptions::new(dt)).unwrap();
    // Actuator poles (Butterworth at 20 rad/s): −20 and −10 ± 17.3i; model roots known exactly.
    let mut max_re = syn.eigenvalues.iter().map(|z| z.re).fold(f64::MIN, f64::max);
    max_re = max_re.max(-10.0);
    let expect = (max_re * dt).exp();
    assert!(rel(plant.spectral_radius(), expect) < 1e-9, "{} vs {expect}", plant.spectral_radius());

    // A slow unstable root (doubles in ln 2 / 0.5 = 1.39 s) runs, named, with its time to double.
    let m = model_from_matrices(dmatrix![0.5], dmatrix![1.0, 0.0, 0.0], dmatrix![1.0], dmatrix![0.0, 0.0, 0.0]);
    let p = DiscretePlant::new(&m, &specs, PlantOptions::new(0.01)).unwrap();
    assert!(rel(p.spectral_radius(), (0.005f64).exp()) < 1e-12);
    let u = p.unstable_modes();
    assert_eq!(u.len(), 1, "{u:?}");
    assert!(rel(u[0].time_to_double_s, std::f64::consts::LN_2 / 0.5) < 1e-9 && !u[0].is_broken());
    // A fast one (doubles in 0.14 s): refused, then accepted with allow_unstable.
    let m = model_from_matrices(dmatrix![5.0], dmatrix![1.0, 0.0, 0.0], dmatrix![1.0], dmatrix![0.0, 0.0, 0.0]);
    let err = DiscretePlant::new(&m, &specs, PlantOptions::new(0.01)).unwrap_err();
    assert!(matches!(err, PlantError::Unstable { .. }), "{err}");
    assert!(err.to_string().contains("allow_unstable") && err.to_string().contains("doubles in 0.139 s"), "{err}");
    let mut o = PlantOptions::new(0.01);
    o.allow_unstable = true;
    let p = DiscretePlant::new(&m, &specs, o).unwrap();
    assert!(rel(p.spectral_radius(), (0.05f64).exp()) < 1e-12);
}

#[test]
fn integrator_root_is_accepted_as_stable() {
    // ẋ = δ (a pure integrator: λ = 0 → discrete 1 exactly).
    let m = model_from_matrices(dmatrix![0.0], dmatrix![1.0, 0.0, 0.0], dmatrix![1.0], dmatrix![0.0, 0.0, 0.0]);
    let p = DiscretePlant::new(&m, &[ActuatorSpec::default()], PlantOptions::new(1e-3)).unwrap();
    assert!((p.spectral_radius() - 1.0).abs() < 1e-12);
}

/// A 1-state dummy model whose outputs are δ̇ (through D) and x, with ẋ = δ̈ (through B).
fn accel_probe_model() -> aeroplant::statespace::ContinuousModel {
    // u = [δ, δ̇, δ̈]; ẋ = −0·x + δ̈; outputs: y0 = x, y1 = δ̇ (D), y2 = δ̈ (D).
    model_from_matrices(
        dmatrix![0.0],
        dmatrix![0.0, 0.0, 1.0],
        dmatrix![1.0; 0.0; 0.0],
        dmatrix![0.0, 0.0, 0.0; 0.0, 1.0, 0.0; 0.0, 0.0, 1.0],
    )
}

#[test]
fn second_order_step_response_matches_analytic() {
    let (wn, z, amp, dt) = (20.0f64, 0.7f64, 0.01, 1e-3);
    let m = accel_probe_model();
    let spec = no_limits(ActuatorDynamics::second_order(wn, z));
    let mut p = DiscretePlant::new(&m, &[spec], PlantOptions::new(dt)).unwrap();
    let di = p.output_index("delta_s0").unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    let wd = wn * (1.0 - z * z).sqrt();
    for k in 1..=600 {
        p.step(&[amp], &mut y);
        let t = k as f64 * dt;
        let e = (-z * wn * t).exp();
        let delta = amp * (1.0 - e * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin()));
        let rate = amp * wn / (1.0 - z * z).sqrt() * e * (wd * t).sin();
        let accel = -wn * wn * delta - 2.0 * z * wn * rate + wn * wn * amp;
        assert!((y[di] - delta).abs() < 1e-13, "δ at t={t}: {} vs {delta}", y[di]);
        assert!((y[1] - rate).abs() < 1e-11, "δ̇ at t={t}");
        // δ̈ has a direct feedthrough from δ_cmd (output y2 = D_δ̈ · δ̈).
        assert!((y[2] - accel).abs() < 1e-9, "δ̈ at t={t}: {} vs {accel}", y[2]);
        // ẋ = δ̈ ⇒ x = δ̇ (x(0) = δ̇(0) = 0): the feedthrough reached the state equation.
        assert!((y[0] - rate).abs() < 1e-11, "∫δ̈ at t={t}: {} vs {rate}", y[0]);
    }
}

#[test]
fn third_order_butterworth_step_response_matches_analytic() {
    let (w, amp, dt) = (20.0f64, 0.02, 5e-4);
    let m = accel_probe_model();
    let spec = no_limits(ActuatorDynamics::third_order_butterworth(w));
    let mut p = DiscretePlant::new(&m, &[spec], PlantOptions::new(dt)).unwrap();
    let di = p.output_index("delta_s0").unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    let s3 = 3f64.sqrt();
    for k in 1..=2000 {
        p.step(&[amp], &mut y);
        let t = k as f64 * dt * w;
        let delta = amp * (1.0 - (-t).exp() - 2.0 / s3 * (-t / 2.0).exp() * (s3 / 2.0 * t).sin());
        assert!((y[di] - delta).abs() < 1e-13, "δ at ωt={t}: {} vs {delta}", y[di]);
        assert!((y[0] - y[1]).abs() < 1e-12, "x = ∫δ̈ must equal δ̇");
    }
}

#[test]
fn rate_and_position_limits_saturate_the_actuator_state() {
    let m = accel_probe_model();
    let spec = ActuatorSpec {
        dynamics: ActuatorDynamics::third_order_butterworth(20.0),
        limits: ActuatorLimits { min: -0.2, max: 0.3, rate: 0.5 },
        trim: 0.0,
    };
    let dt = 1e-3;
    let mut p = DiscretePlant::new(&m, &[spec], PlantOptions::new(dt)).unwrap();
    let di = p.output_index("delta_s0").unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    let mut prev = 0.0;
    let mut saw_sat = false;
    let mut max_d = f64::MIN;
    for _ in 0..3000 {
        let o = p.step(&[0.3], &mut y);
        saw_sat |= o == StepOutcome::Saturated;
        let x = p.state();
        assert!(x[1].abs() <= 0.5 + 1e-15, "rate state {}", x[1]);
        assert!(x[0] <= 0.3 && x[0] >= -0.2);
        // The rate limit bounds the per-step change of δ (plus the integration of one step).
        assert!(y[di] - prev <= 0.5 * dt * 1.05, "Δδ per step {}", y[di] - prev);
        prev = y[di];
        max_d = max_d.max(y[di]);
    }
    assert!(saw_sat);
    // Commanded at the stop: Butterworth overshoot is clipped, δ ends exactly on the stop.
    assert_eq!(max_d, 0.3);
    assert!((y[di] - 0.3).abs() < 1e-9);
}

#[test]
fn clamp_zeroes_outward_rate_at_a_stop() {
    let spec = ActuatorSpec {
        dynamics: ActuatorDynamics::default(),
        limits: ActuatorLimits { min: -0.1, max: 0.1, rate: 1.0 },
        trim: 0.0,
    };
    let c = ActuatorClamp::new(0, &spec);
    let mut x = [0.15, 0.4, 2.0];
    assert!(c.apply(&mut x));
    assert_eq!(x, [0.1, 0.0, 0.0]);
    let mut x = [-0.1, -0.2, 3.0]; // at the lower stop, accelerating back inward
    c.apply(&mut x);
    assert_eq!(x, [-0.1, 0.0, 3.0]);
    let mut x = [0.0, 1.5, 1.0];
    c.apply(&mut x);
    assert_eq!(x, [0.0, 1.0, 0.0]);
}

#[test]
fn trim_offsets_commands_and_delta_outputs() {
    let syn = synthetic_aircraft(1, 0, &["elevator"], 1);
    let spec = ActuatorSpec { trim: 0.05, ..ActuatorSpec::default() };
    let mut p = DiscretePlant::new(&syn.model, &[spec], PlantOptions::new(1e-3)).unwrap();
    let di = p.output_index("delta_elevator").unwrap();
    assert_eq!(p.outputs()[di], 0.05);
    let mut y = vec![0.0; p.n_outputs()];
    for _ in 0..100 {
        p.step(&[0.05], &mut y);
    }
    // Commanding trim keeps the perturbation model at rest.
    assert!(p.state().iter().all(|&v| v == 0.0));
    assert_eq!(y[di], 0.05);
}

#[test]
fn invalid_input_does_not_advance() {
    let syn = synthetic_aircraft(1, 0, &["a", "b"], 1);
    let mut p = DiscretePlant::new(&syn.model, &[ActuatorSpec::default(); 2], PlantOptions::new(1e-3)).unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    p.step(&[0.01, 0.0], &mut y);
    let x0 = p.state().to_vec();
    assert_eq!(p.step(&[0.01], &mut y), StepOutcome::InvalidInput);
    assert_eq!(p.step(&[f64::NAN, 0.0], &mut y), StepOutcome::InvalidInput);
    assert_eq!(p.state(), &x0[..]);
    assert_eq!(p.steps(), 1);
}

#[test]
fn divergence_guard_freezes_state_and_never_writes_nan() {
    // Fast unstable root: ẋ = 50 x + δ.
    let m = model_from_matrices(dmatrix![50.0], dmatrix![100.0, 0.0, 0.0], dmatrix![1.0], dmatrix![0.0, 0.0, 0.0]);
    let opts = PlantOptions { dt_s: 1e-2, allow_unstable: true, max_state_norm: 1e3 };
    let mut p = DiscretePlant::new(&m, &[ActuatorSpec::default()], opts).unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    let mut diverged_at = None;
    let mut last_ok = vec![];
    for k in 0..10_000 {
        match p.step(&[0.1], &mut y) {
            StepOutcome::Diverged => {
                diverged_at = Some(k);
                break;
            }
            _ => last_ok = y.clone(),
        }
    }
    let k = diverged_at.expect("must diverge");
    assert!(k > 0);
    assert!(p.is_diverged());
    assert_eq!(y, last_ok, "y keeps its last finite value");
    let frozen = p.state().to_vec();
    assert!(frozen.iter().map(|v| v * v).sum::<f64>().sqrt() <= 1e3);
    for _ in 0..10 {
        assert_eq!(p.step(&[0.1], &mut y), StepOutcome::Diverged);
        assert!(y.iter().all(|v| v.is_finite()));
        assert_eq!(p.state(), &frozen[..]);
    }
    assert_eq!(p.set_state_by_output_name("y0", 0.0), Err(IcError::Diverged));
    p.reset_to_trim();
    assert!(!p.is_diverged());
    assert_ne!(p.step(&[0.0], &mut y), StepOutcome::Diverged);

    // Non-finite blow-up inside one step (huge bound) is caught too.
    let opts = PlantOptions { dt_s: 10.0, allow_unstable: true, max_state_norm: f64::INFINITY };
    let mut p = DiscretePlant::new(&m, &[ActuatorSpec::default()], opts).unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    let mut seen = false;
    for _ in 0..200 {
        if p.step(&[0.1], &mut y) == StepOutcome::Diverged {
            seen = true;
            break;
        }
        assert!(y.iter().all(|v| v.is_finite()));
    }
    assert!(seen);
    assert!(y.iter().all(|v| v.is_finite()));
}

#[test]
fn initial_conditions_by_output_name() {
    let syn = synthetic_aircraft(2, 1, &["elevator", "aileron"], 11);
    let mut p = DiscretePlant::new(&syn.model, &[ActuatorSpec::default(); 2], PlantOptions::new(1e-3)).unwrap();
    p.set_state_by_output_name("theta", 0.1).unwrap();
    p.set_state_by_output_name("beta", -0.02).unwrap();
    p.set_state_by_output_name("eta_1", 0.003).unwrap();
    p.set_state_by_output_name("delta_aileron", 0.05).unwrap();
    let y = p.outputs().to_vec();
    let at = |n: &str| y[p.output_index(n).unwrap()];
    assert_eq!(at("theta"), 0.1);
    assert_eq!(at("beta"), -0.02);
    assert_eq!(at("eta_1"), 0.003);
    assert_eq!(at("delta_aileron"), 0.05);
    assert_eq!(at("u"), 0.0);
    assert_eq!(at("delta_elevator"), 0.0);
    assert_eq!(p.set_state_by_output_name("nope", 1.0), Err(IcError::UnknownOutput));
    assert_eq!(p.set_state_by_output_name("theta", f64::NAN), Err(IcError::NonFinite));
    assert!(matches!(p.set_state_by_output_name("delta_aileron", 2.0), Err(IcError::OutOfLimits { .. })));
    p.reset_to_trim();
    assert!(p.state().iter().all(|&v| v == 0.0));
}

#[test]
fn initial_condition_on_a_combined_output_is_minimal_norm() {
    // y0 = x0 + 2 x1: minimal-norm Δx = [1, 2] v / 5.
    let m = model_from_matrices(
        dmatrix![-1.0, 0.0; 0.0, -2.0],
        dmatrix![1.0, 0.0, 0.0; 0.0, 0.0, 0.0],
        dmatrix![1.0, 2.0; 0.0, 0.0],
        dmatrix![0.0, 0.0, 0.0; 1.0, 0.0, 0.0],
    );
    let mut p = DiscretePlant::new(&m, &[ActuatorSpec::default()], PlantOptions::new(1e-3)).unwrap();
    p.set_state_by_output_name("y0", 0.5).unwrap();
    let x = p.state();
    let na = 3; // actuator states first
    assert!((x[na] - 0.1).abs() < 1e-15 && (x[na + 1] - 0.2).abs() < 1e-15);
    assert!((p.outputs()[0] - 0.5).abs() < 1e-15);
    // y1 = δ (through D only): it depends on the actuator state, so it is settable...
    p.set_state_by_output_name("y1", 0.01).unwrap();
    // ...but a model with a pure-feedthrough output that no state reaches is refused.
    let m2 = model_from_matrices(dmatrix![-1.0], dmatrix![0.0, 0.0, 1.0], dmatrix![0.0], dmatrix![0.0, 0.0, 0.0]);
    let mut p2 = DiscretePlant::new(&m2, &[ActuatorSpec::default()], PlantOptions::new(1e-3)).unwrap();
    assert_eq!(p2.set_state_by_output_name("y0", 1.0), Err(IcError::NotStateDependent));
}

#[test]
fn combined_system_layout_and_validation() {
    let syn = synthetic_aircraft(2, 1, &["elevator", "rudder"], 5);
    let specs = [
        ActuatorSpec::default(),
        ActuatorSpec { dynamics: ActuatorDynamics::second_order(30.0, 0.6), ..Default::default() },
    ];
    let sys = combine(&syn.model, &specs).unwrap();
    assert_eq!(sys.n_actuator_states, 5);
    assert_eq!(sys.n_states(), 5 + syn.model.n_states());
    assert_eq!(sys.state_names[0], "act:elevator:delta");
    assert_eq!(sys.state_names[3], "act:rudder:delta");
    let names: Vec<&str> = sys.outputs.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(&names[..8], &["u", "w", "q", "theta", "beta", "p", "r", "phi"]);
    assert_eq!(&names[names.len() - 5..names.len() - 3], &["delta_elevator", "delta_rudder"]);
    assert_eq!(&names[names.len() - 3..], &["total_V_m_s", "total_alpha_rad", "total_theta_rad"]);
    // Second-order feedthrough: model B's δ̈ column times ωn² lands in the combined B.
    let nm = syn.model.n_states();
    for i in 0..nm {
        let expect = syn.model.b[(i, 2 * 2 + 1)] * 900.0;
        assert!((sys.b[(5 + i, 1)] - expect).abs() <= 1e-12 * expect.abs().max(1.0));
    }
    assert!(matches!(combine(&syn.model, &specs[..1]), Err(PlantError::ActuatorCount { .. })));
    let mut bad = syn.model.clone();
    bad.a[(0, 0)] = f64::NAN;
    assert!(matches!(combine(&bad, &specs), Err(PlantError::Model(_))));
    let bad_spec =
        ActuatorSpec { dynamics: ActuatorDynamics::ThirdOrder { a0: 100.0, a1: 1.0, a2: 1.0 }, ..Default::default() };
    let e = combine(&syn.model, &[bad_spec, specs[1]]).unwrap_err();
    assert!(e.to_string().contains("elevator"), "{e}");
}

#[test]
fn two_plants_are_bit_identical() {
    let syn = synthetic_aircraft(5, 4, &["e", "a", "r"], 99);
    let specs = [ActuatorSpec::default(); 3];
    let mut p1 = DiscretePlant::new(&syn.model, &specs, PlantOptions::new(1e-3)).unwrap();
    let mut p2 = p1.clone();
    let (mut y1, mut y2) = (vec![0.0; p1.n_outputs()], vec![0.0; p1.n_outputs()]);
    for k in 0..2000u64 {
        let u = [0.01 * (k as f64 * 0.01).sin(), 0.002, -0.003 * (k % 7) as f64];
        p1.step(&u, &mut y1);
        p2.step(&u, &mut y2);
        assert!(y1.iter().zip(&y2).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}

#[test]
fn plant_info_describes_the_plant() {
    let syn = synthetic_aircraft(2, 1, &["elevator", "rudder"], 5);
    let specs = [
        ActuatorSpec::default(),
        ActuatorSpec { dynamics: ActuatorDynamics::second_order(30.0, 0.6), ..Default::default() },
    ];
    let p = DiscretePlant::new(&syn.model, &specs, PlantOptions::new(1e-3)).unwrap();
    let info = p.info();
    assert_eq!((info.n_states, info.n_actuator_states, info.n_inputs), (p.n_states(), 5, 2));
    assert_eq!(info.n_unstable_eigenvalues, 0);
    assert_eq!(info.actuators[1].coefficients, vec![30.0, 0.6]);
    let j = serde_json::to_value(&info).unwrap();
    assert_eq!(j["outputs"][3]["name"], "theta");
    assert_eq!(j["dt_s"], 1e-3);
}
