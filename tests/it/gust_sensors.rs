//! Gust columns and sensors of the bundled male-uav case: the steady gust against the measured
//! derivatives, sensor outputs against independent kinematics and forces, the 1 − cos gust
//! response against Pratt–Walker, and bit-identical seeded turbulence.
//!
//! (The transfer-function identity of the gust columns, state space against the modal equation
//! with the same fitted Q, is in `transfer_identity`: it runs over every input channel.)

use std::path::Path;

use aeroplant::cli::model_args::{self, ModelArgs};
use aeroplant::disturbance::{
    parse_gust_spec, parse_turbulence_spec, pratt_walker_delta_n, Disturbances, PrattWalkerInput, Turbulence,
};
use aeroplant::plant::{ActuatorSpec, DiscretePlant, GustInput, PlantOptions};
use aeroplant::runtime::simulate::{simulate_through, Inputs};
use aeroplant::unified::aeroelastic::ElasticSelection;
use aeroplant::unified::Scenario;
use clap::Parser;
use nalgebra::{DVector, Vector3};

#[derive(Parser)]
struct Wrap {
    #[command(flatten)]
    m: ModelArgs,
}

fn loaded() -> model_args::Loaded {
    model_args::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/male-uav")).unwrap()
}

fn built(l: &model_args::Loaded, sc: Scenario, elastic: usize) -> aeroplant::spec::Built {
    let a = Wrap::parse_from(["x"]).m;
    model_args::assemble_with(l, &a, sc, ElasticSelection::FirstN(elastic)).unwrap()
}

fn plant(model: &aeroplant::statespace::ContinuousModel, dt: f64) -> DiscretePlant {
    let acts: Vec<ActuatorSpec> = model.surfaces.iter().map(|_| ActuatorSpec::default()).collect();
    let mut o = PlantOptions::new(dt);
    o.allow_unstable = true;
    DiscretePlant::new(model, &acts, o).unwrap()
}

/// In the rigid rows (derivatives substituted) a gust of angle a is exactly an α = a (w_gust)
/// or β = −a (v_gust) perturbation: the gust columns of A0 equal the α and β force columns,
/// written out here from the derivative model and the stability-to-body rotation, in all four
/// scenarios. Tolerance: a few ulps of the largest entry.
#[test]
fn a_steady_uniform_gust_acts_as_the_measured_alpha_and_beta_derivatives() {
    let l = loaded();
    let c = &l.case;
    let d = c.derivatives.as_ref().unwrap();
    let (s, cref, span) = (c.reference.s.unwrap(), c.reference.c_ref, c.reference.b_span.unwrap());
    let (sa, ca) = c.flight.alpha0_rad.sin_cos();
    // Stability-axis forces and moments per unit α (X, Z, M) and per unit β (Y, L, N), per q.
    let (xa, za, ma) = (s * (d.cl0 - d.cd_alpha), -s * (d.cl_alpha + d.cd0), s * cref * d.cm_alpha);
    let (yb, lb, nb) = (s * d.cy_beta, s * span * d.cl_beta, s * span * d.cn_beta);
    // Body = R(α0) stability: x_b = cos α0 x_s − sin α0 z_s, z_b = sin α0 x_s + cos α0 z_s.
    let w_col = [ca * xa - sa * za, 0.0, sa * xa + ca * za, 0.0, ma, 0.0];
    let v_col = [0.0, -yb, 0.0, -(ca * lb - sa * nb), 0.0, -(sa * lb + ca * nb)];
    for (sc, ne) in [
        (Scenario::FlightDynamics, 0),
        (Scenario::FullFrequency, 0),
        (Scenario::QuasiSteadyAeroelastic, 6),
        (Scenario::Aeroelastic, 6),
    ] {
        let b = built(&l, sc, ne);
        let ae = &b.result.aero;
        // The gust columns follow the channels: the surfaces and the engine's throttle.
        let nc = c.channels().len();
        assert_eq!(ae.gusts.len(), 2, "{}", sc.name());
        let scale = w_col.iter().chain(&v_col).fold(0.0f64, |m, x| m.max(x.abs()));
        for i in 0..6 {
            for (k, col) in [w_col, v_col].iter().enumerate() {
                let got = ae.a0c[(i, nc + k)];
                assert!(
                    (got - col[i]).abs() <= 16.0 * f64::EPSILON * scale,
                    "{}: rigid row {i}, gust column {k}: {got} vs the derivatives' {}",
                    sc.name(),
                    col[i]
                );
            }
        }
    }
}

fn sensor_rows(model: &aeroplant::statespace::ContinuousModel, sensor: &str) -> usize {
    model.outputs.iter().position(|o| o.name == format!("{sensor}_fx")).unwrap_or_else(|| panic!("{sensor}_fx"))
}

/// Flight-dynamics scenario: the IMU's specific force is the model's own aerodynamic and
/// control force over the mass, plus ω̇ × r for its offset r from the c.g. The force is taken
/// from the RFA matrices (A0 without its gravity / trim-force-rotation part −[F0]×/q, which is
/// rebuilt here from m, g and θ0), not from the sensor rows. Random state and input; tolerance
/// 1e-10 relative (a few products of O(10) terms).
#[test]
fn the_rigid_imu_reads_the_aerodynamic_force_over_the_mass() {
    let l = loaded();
    let c = &l.case;
    let b = built(&l, Scenario::FlightDynamics, 0);
    let m = &b.result.assembled.model;
    let ae = &b.result.aero;
    let n = 6;
    let nch = m.n_channels();
    let (q, v, bs) = (c.flight.q(), c.flight.v, c.reference.b_semichord);
    let mass = c.mass.as_ref().unwrap().m;
    let g0 = Vector3::new(-c.flight.g * c.flight.theta0_rad.sin(), 0.0, c.flight.g * c.flight.theta0_rad.cos());
    let f0 = -mass * g0;
    let r_imu = Vector3::from_row_slice(&c.sensors[0].position_body_m.unwrap());
    let mut seed = 7u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    let x = DVector::from_fn(m.n_states(), |_, _| 0.1 * rnd());
    let u = DVector::from_fn(m.n_inputs(), |_, _| 0.05 * rnd());
    let xdd = (&m.a * &x + &m.b * &u).rows(n, n).into_owned();
    let (xi, xid) = (x.rows(0, n).into_owned(), x.rows(n, n).into_owned());
    let (v0, v1, v2) = (u.rows(0, nch).into_owned(), u.rows(nch, nch).into_owned(), u.rows(2 * nch, nch).into_owned());
    let bv = bs / v;
    let mut a0 = ae.a0.clone();
    // Remove gravity: A0 holds −[F0]×/q on the force rows' rotation columns.
    let f0x = nalgebra::Matrix3::new(0.0, -f0[2], f0[1], f0[2], 0.0, -f0[0], -f0[1], f0[0], 0.0);
    for i in 0..3 {
        for j in 0..3 {
            a0[(i, 3 + j)] += f0x[(i, j)] / q;
        }
    }
    let force = (&a0 * &xi + &ae.a1 * &xid * bv + &ae.a2 * &xdd * (bv * bv) + &ae.a0c * &v0 + &ae.a1c * &v1 * bv
        + &ae.a2c * &v2 * (bv * bv))
        * q
        // The surfaces' inertial reaction on the body (M_c δ̈) is a contact force too.
        - &b.result.structure.m_c * &v2;
    let omega_dot = Vector3::new(xdd[3], xdd[4], xdd[5]);
    let expect = Vector3::new(force[0], force[1], force[2]) / mass + omega_dot.cross(&r_imu);
    let y = &m.c * &x + &m.d * &u;
    let row = sensor_rows(m, "imu");
    for i in 0..3 {
        let got = y[row + i];
        assert!(
            (got - expect[i]).abs() <= 1e-10 * expect.norm().max(1e-3),
            "imu_f{}: {got} vs force/m + ω̇×r {}",
            ["x", "y", "z"][i],
            expect[i]
        );
    }
}

/// Aeroelastic model (6 elastic modes), 1 − cos gust plus an aileron doublet: the wing-tip
/// accelerometer's reading equals the second difference of its total displacement PHS_t ξ
/// (from the plant's states), plus the gravity term φ × g0 with φ = PHS_r ξ, to discretisation
/// error O(dt²); its elastic displacement output is PHS_t,e ξ_e.
#[test]
fn sensor_accelerations_are_the_second_difference_of_the_displacements() {
    let l = loaded();
    let c = &l.case;
    let b = built(&l, Scenario::Aeroelastic, 6);
    let m = &b.result.assembled.model;
    let dt = 1e-3;
    let mut p = plant(m, dt);
    let sen = b.result.structure.sensors.iter().find(|s| s.name == "wingtip_R").unwrap();
    let n = b.result.mode_idx.len();
    let na = p.combined().n_actuator_states;
    let row = p.output_index("wingtip_R_fx").unwrap();
    let g0 = Vector3::new(-c.flight.g * c.flight.theta0_rad.sin(), 0.0, c.flight.g * c.flight.theta0_rad.cos());
    let dist = {
        let mut d = Disturbances::new(c.flight.v, None).unwrap();
        d.schedule_gust(parse_gust_spec("1-cos:axis=vertical,H=15,U=2,t0=0.05").unwrap()).unwrap();
        d
    };
    let mut g = GustInput::new(dist, p.gusts(), dt).unwrap();
    p.set_gust_angles(g.initial_angles());
    let ia = p.surfaces().iter().position(|s| s == "aileron_R").unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    let mut cmd = p.trim_command().to_vec();
    let (mut pos, mut acc, mut rot) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..1500u64 {
        cmd[ia] = p.trim_command()[ia] + if (200..400).contains(&k) { 0.01 } else { 0.0 };
        let rates = g.rates((k + 1) as f64 * dt).to_vec();
        p.step_with_gust(&cmd, &rates, &mut y);
        let xi = DVector::from_fn(n, |i, _| p.state()[na + i]);
        let d = sen.phs.rows(0, 3) * &xi;
        let phi = sen.phs.rows(3, 3) * &xi;
        pos.push(Vector3::new(d[0], d[1], d[2]));
        rot.push(Vector3::new(phi[0], phi[1], phi[2]));
        acc.push(Vector3::new(y[row], y[row + 1], y[row + 2]));
        // The elastic displacement output.
        let xe = DVector::from_fn(n, |i, _| if i >= 6 { xi[i] } else { 0.0 });
        let de = sen.phs.rows(0, 3) * xe;
        for a in 0..3 {
            assert!((y[row + 6 + a] - de[a]).abs() <= 1e-12 * de.norm().max(1e-9), "elastic displacement");
        }
    }
    let mut worst = 0.0f64;
    let mut scale = 0.0f64;
    for k in 1..pos.len() - 1 {
        let fd = (pos[k + 1] - 2.0 * pos[k] + pos[k - 1]) / (dt * dt) + rot[k].cross(&g0);
        // The plant's outputs are at the end of each step with the input held over it; the
        // second difference is centred on step k.
        worst = worst.max((fd - acc[k]).norm());
        scale = scale.max(acc[k].norm());
    }
    eprintln!("wing-tip specific force vs second difference: max |Δ| {worst:.3e} m/s² of max {scale:.3e}");
    assert!(scale > 0.1, "the gust and the doublet excite the wing tip ({scale})");
    assert!(worst < 2e-2 * scale, "second difference {worst} vs reading scale {scale}");
}

/// The wing-tip accelerometer shows the first wing bending mode in a gust response: the
/// spectrum of its reading relative to the fuselage IMU (which removes the rigid-body response)
/// after a short vertical 1 − cos gust peaks in the resonance band of the model's E01 root. At
/// V = 50 m/s that root is heavily damped by the air (ζ ≈ 0.4; 2.52 Hz in vacuo), so an
/// acceleration spectrum peaks between the damped frequency ω_d and ω_n / √(1 − 2ζ²), where the
/// acceleration response of a damped mode is largest; no other root lies in that band.
#[test]
fn a_wing_tip_accelerometer_shows_the_first_wing_bending_mode() {
    let l = loaded();
    let b = built(&l, Scenario::Aeroelastic, 6);
    let m = &b.result.assembled.model;
    let dt = 1e-3;
    let mut p = plant(m, dt);
    let mut d = Disturbances::new(l.case.flight.v, None).unwrap();
    d.schedule_gust(parse_gust_spec("1-cos:axis=vertical,H=5,U=2,t0=0.1").unwrap()).unwrap();
    let mut g = GustInput::new(d, p.gusts(), dt).unwrap();
    let sim = simulate_through(&mut p, Inputs::Rows(&[]), 8192, Some(&mut g)).unwrap();
    let row = p.output_index("wingtip_R_fz").unwrap();
    let imu = p.output_index("imu_fz").unwrap();
    let x: Vec<f64> = sim.rows.iter().map(|r| r.y[row] - r.y[imu]).collect();
    let nfft = x.len();
    let bin = 1.0 / (nfft as f64 * dt);
    let mut best = (0.0, 0.0);
    for k in 1..nfft / 2 {
        let f = k as f64 * bin;
        if !(1.0..20.0).contains(&f) {
            continue;
        }
        let (mut re, mut im) = (0.0, 0.0);
        for (i, v) in x.iter().enumerate() {
            let ph = -2.0 * std::f64::consts::PI * (k * i) as f64 / nfft as f64;
            re += v * ph.cos();
            im += v * ph.sin();
        }
        if re * re + im * im > best.1 {
            best = (f, re * re + im * im);
        }
    }
    let roots = aeroplant::analysis::named_roots(&b.result.assembled).unwrap();
    let e01 = roots.iter().find(|r| r.mode.contains("E01") && r.im > 0.0).expect("E01 root");
    let two_pi = 2.0 * std::f64::consts::PI;
    let zeta = e01.zeta.expect("oscillatory");
    let (f_d, f_n) = (e01.im / two_pi, e01.wn / two_pi);
    let f_acc = f_n / (1.0 - 2.0 * zeta * zeta).max(1e-6).sqrt();
    eprintln!(
        "wing-tip accelerometer (relative to the IMU): spectral peak at {:.3} Hz; the model's E01 root: damped {f_d:.3} \
         Hz, natural {f_n:.3} Hz, ζ = {zeta:.3}, acceleration peak of such a mode {f_acc:.3} Hz (2.519 Hz in vacuo)",
        best.0
    );
    assert!(
        best.0 >= f_d - bin && best.0 <= f_acc + bin,
        "peak at {} Hz outside the E01 band [{f_d}, {f_acc}] Hz",
        best.0
    );
    for r in roots.iter().filter(|r| r.im > 0.0 && !r.mode.contains("E01")) {
        let f = r.im / two_pi;
        assert!(!(f_d - bin..=f_acc + bin).contains(&f), "{} at {f} Hz is in the band", r.mode);
    }
}

/// Rigid, quasi-steady (flight-dynamics scenario) peak load factor in a 1 − cos gust of
/// gradient 12.5 c̄ against Pratt–Walker (NACA Report 1206): Δn = K_g ρ U V a / (2 W/S),
/// K_g = 0.88 μ / (5.3 + μ), μ = 2 (W/S) / (ρ c̄ a g), with a = CL_α of the derivatives.
/// Pratt–Walker's K_g was fitted to a plunging wing with unsteady lift growth (Küssner,
/// Wagner) and no pitch; the model has quasi-steady lift (no lift growth: higher load), pitch
/// freedom with a stable static margin (the nose weather-cocks into the gust: lower load) and
/// the tail's α̇ lag. The comparison is stated, with a 25 % band.
#[test]
fn the_rigid_one_minus_cosine_gust_load_is_near_pratt_walker() {
    let l = loaded();
    let c = &l.case;
    let b = built(&l, Scenario::FlightDynamics, 0);
    let m = &b.result.assembled.model;
    let dt = 1e-3;
    let mut p = plant(m, dt);
    let (v, u_gust) = (c.flight.v, 3.0);
    let h = 12.5 * c.reference.c_ref;
    let mut d = Disturbances::new(v, None).unwrap();
    d.schedule_gust(parse_gust_spec(&format!("1-cos:axis=vertical,H={h},U={u_gust},t0=0.1")).unwrap()).unwrap();
    let mut g = GustInput::new(d, p.gusts(), dt).unwrap();
    let sim = simulate_through(&mut p, Inputs::Rows(&[]), 3000, Some(&mut g)).unwrap();
    let fz = p.output_index("imu_fz").unwrap();
    // Load factor increment: Δn = −f_z / g (z down).
    let dn_model = sim.rows.iter().map(|r| -r.y[fz] / c.flight.g).fold(f64::MIN, f64::max);
    let mass = c.mass.as_ref().unwrap().m;
    let s = c.reference.s.unwrap();
    let pw = pratt_walker_delta_n(&PrattWalkerInput {
        wing_loading_n_m2: mass * c.flight.g / s,
        density_kg_m3: c.flight.rho,
        mean_chord_m: c.reference.c_ref,
        lift_curve_slope_per_rad: c.derivatives.as_ref().unwrap().cl_alpha,
        airspeed_m_s: v,
        gust_velocity_m_s: u_gust,
        g_m_s2: c.flight.g,
    })
    .unwrap();
    let quasi_static =
        c.flight.rho * u_gust * v * c.derivatives.as_ref().unwrap().cl_alpha / (2.0 * mass * c.flight.g / s);
    eprintln!(
        "1-cos gust H = {h:.3} m, U = {u_gust} m/s: model Δn = {dn_model:.4}, Pratt–Walker Δn = {:.4} (μ = {:.2}, K_g = \
         {:.3}), sharp-edged quasi-static Δn = {quasi_static:.4}; model / Pratt–Walker = {:.3}",
        pw.delta_n,
        pw.mass_ratio,
        pw.alleviation_factor,
        dn_model / pw.delta_n
    );
    assert!(dn_model > 0.0 && dn_model < quasi_static, "an upward gust loads the aircraft, less than sharp-edged");
    assert!((dn_model / pw.delta_n - 1.0).abs() < 0.25, "model {dn_model} vs Pratt–Walker {}", pw.delta_n);
}

/// The same seed gives bit-identical runs; another seed another run; a reset replays the run.
#[test]
fn seeded_turbulence_runs_are_bit_identical() {
    let l = loaded();
    let b = built(&l, Scenario::Aeroelastic, 6);
    let m = &b.result.assembled.model;
    let dt = 1e-3;
    let v = l.case.flight.v;
    let run = |seed: u64| {
        let mut p = plant(m, dt);
        let spec = parse_turbulence_spec(&format!("dryden:level=moderate,alt=300,seed={seed}"), v).unwrap();
        let d = Disturbances::new(v, Some(Turbulence::new(spec, dt).unwrap())).unwrap();
        let mut g = GustInput::new(d, p.gusts(), dt).unwrap();
        let a = simulate_through(&mut p, Inputs::Rows(&[]), 2000, Some(&mut g)).unwrap();
        p.reset_to_trim();
        g.reset();
        let b = simulate_through(&mut p, Inputs::Rows(&[]), 2000, Some(&mut g)).unwrap();
        assert_eq!(a, b, "a reset replays the same turbulence");
        a
    };
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a, b);
    assert_ne!(a, c);
    let w = run(7).rows.iter().map(|r| r.y[r.y.len() - 2].abs()).fold(0.0, f64::max);
    assert!(w > 1e-3, "the turbulence reaches the gust angle output ({w})");
}

/// Lockstep through seeded turbulence and a gust started by a control op: a run over zenoh and
/// a run over iceoryx2 (after a reset) of the same daemon give bit-identical states.
#[test]
fn lockstep_through_turbulence_is_bit_identical_over_both_transports() {
    use crate::harness::{daemon, fixture, iox2_client, zenoh_client, Names};
    use aeroplant_proto::client::{PlantClient, Transport};
    use aeroplant_proto::Control;
    use std::time::Duration;
    let n = Names::new("gust_lock");
    let cfg = std::env::temp_dir().join(format!("{}-plant.toml", n.plant_id));
    let mut text = std::fs::read_to_string(fixture("plant.toml")).unwrap();
    text += "\n[turbulence]\nmodel = \"dryden\"\nlevel = \"moderate\"\naltitude_m = 300\nseed = 11\n";
    std::fs::write(&cfg, text).unwrap();
    let mut args = crate::harness::daemon_args(&n, "lockstep");
    args[1] = cfg.to_str().unwrap().to_string();
    let mut d = daemon(&n.plant_id, &args, Duration::from_secs(300));
    d.wait_line("aeroplant: ready", Duration::from_secs(120));
    fn run<T: Transport>(c: &mut PlantClient<T>) -> Vec<Vec<f64>> {
        let s0 = c.reset_and_wait().expect("reset");
        assert_eq!(s0.step_index, 0);
        let gust = Control::Gust { axis: "vertical".into(), gradient_m: 10.0, amplitude_m_s: 2.0, t0_s: Some(0.1) };
        let r = c.control(&gust).expect("gust");
        assert!(r.ok, "{}", r.reason);
        let u = vec![0.0; c.info().surfaces.len()];
        (0..300).map(|_| c.step(&u).expect("step").values.clone()).collect()
    }
    let z = run(&mut zenoh_client(&n));
    let i = run(&mut iox2_client(&n));
    let _ = crate::harness::stop_daemon(d, libc::SIGINT);
    let _ = std::fs::remove_file(&cfg);
    crate::harness::remove_global_mgmt(&n.prefix);
    assert_eq!(z.len(), 300);
    assert!(z == i, "zenoh and iceoryx2 lockstep runs differ");
    let wg = z[0].len() - 2;
    let peak = z.iter().map(|v| v[wg].abs()).fold(0.0, f64::max);
    assert!(peak > 1e-3, "turbulence and the gust reach the plant (|w_gust| up to {peak})");
}
