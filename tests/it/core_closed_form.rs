//! The identity of the paper's Sec. V (Eqs. 27, 30): with no elastic modes and quasi-steady
//! aerodynamics, T_A⁻¹ Ā T_A restricted to (u, w, q, θ) and (β, p, r, φ) equals the classical
//! matrices built directly from the derivatives (src/closed_form.rs, independent code).
//!
//! Tolerance: both sides are O(10) flops per entry from the same inputs, plus one 12×12 LU
//! solve with T_A (cond ≈ V² for the w/β variant); 1e-10 relative leaves ≥ 4 orders of
//! magnitude above the ~1e-15 rounding actually seen.

use std::path::Path;

use aeroplant::analysis::recover::{self, ClosedFormComparison};
use aeroplant::closed_form;
use aeroplant::io::case::{load_case, rigid_modes_from_mass};
use aeroplant::model::{Case, ControlDerivatives, Derivatives, FlightCondition, MassProps, Reference};
use aeroplant::unified;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng as SmallRng;

const TOL: f64 = 1e-10;

fn compare(case: &Case) -> ClosedFormComparison {
    let asm = unified::assemble_flight_dynamics(case).expect("assembly");
    let rec = recover::recover(&asm).expect("unit rigid modes");
    let d = case.derivatives.as_ref().unwrap();
    let m = case.mass.as_ref().unwrap();
    let long = closed_form::longitudinal(d, &case.flight, &case.reference, m);
    let lat = closed_form::lateral(d, &case.flight, &case.reference, m);
    let (long, lat) = match &case.thrust {
        Some(t) => closed_form::with_engine(long, lat, t, d, &case.flight, &case.reference, m),
        None => (long, lat),
    };
    recover::compare(&rec, &long, &lat)
}

#[test]
fn male_uav_closed_form_identity() {
    let case = load_case(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/male-uav")).unwrap();
    let c = compare(&case);
    eprintln!("male-uav closed-form identity: {c:?}");
    assert!(c.max < TOL, "{c:?}");
}

fn rand_sym(rng: &mut SmallRng, lo: f64, hi: f64) -> f64 {
    let x = rng.gen_range(lo..hi);
    if rng.gen_bool(0.5) {
        x
    } else {
        -x
    }
}

fn random_case(seed: u64) -> Case {
    let mut rng = SmallRng::seed_from_u64(seed);
    let v = rng.gen_range(20.0..260.0);
    let alpha0 = rng.gen_range(-4.0f64..12.0).to_radians();
    let gamma0 = rng.gen_range(-15.0f64..15.0).to_radians();
    let flight = FlightCondition {
        v,
        rho: rng.gen_range(0.3..1.3),
        mach: v / 340.0,
        g: 9.80665,
        alpha0_rad: alpha0,
        theta0_rad: alpha0 + gamma0,
        altitude_m: None,
    };
    let c_ref = rng.gen_range(0.3..8.0);
    let reference = Reference {
        s: Some(rng.gen_range(5.0..400.0)),
        c_ref,
        b_semichord: c_ref / 2.0,
        b_span: Some(rng.gen_range(5.0..60.0)),
    };
    let m = rng.gen_range(200.0..80000.0);
    let ixx = m * rng.gen_range(1.0..40.0);
    let izz = m * rng.gen_range(2.0..60.0);
    let mass = MassProps {
        m,
        ixx,
        iyy: m * rng.gen_range(1.0..50.0),
        izz,
        ixz: rand_sym(&mut rng, 0.01, 0.7) * (ixx * izz).sqrt(),
    };
    let mut r = |lo: f64, hi: f64| rand_sym(&mut rng, lo, hi);
    let n_surf = 3;
    let controls = (0..n_surf)
        .map(|j| ControlDerivatives {
            surface: format!("s{j}"),
            cl: r(0.05, 1.0),
            cd: r(0.0, 0.1),
            cm: r(0.05, 2.0),
            cy: r(0.0, 0.3),
            cl_roll: r(0.0, 0.3),
            cn: r(0.0, 0.1),
            cl_dot: r(0.0, 2.0),
            cd_dot: r(0.0, 0.2),
            cm_dot: r(0.0, 4.0),
            cy_dot: r(0.0, 0.5),
            cl_roll_dot: r(0.0, 0.5),
            cn_dot: r(0.0, 0.2),
        })
        .collect();
    let d = Derivatives {
        cl0: r(0.1, 1.2),
        cd0: r(0.01, 0.1),
        cm0: r(0.0, 0.05),
        cl_alpha: r(2.0, 7.0),
        cd_alpha: r(0.0, 0.5),
        cm_alpha: r(0.1, 2.0),
        cl_q: r(1.0, 10.0),
        cm_q: r(2.0, 30.0),
        cd_q: r(0.0, 0.5),
        cl_alphadot: r(0.2, 3.0),
        cm_alphadot: r(0.5, 10.0),
        cl_u: r(0.0, 0.2),
        cd_u: r(0.0, 0.05),
        cm_u: r(0.0, 0.05),
        cy_beta: r(0.1, 1.0),
        cl_beta: r(0.01, 0.2),
        cn_beta: r(0.01, 0.2),
        cy_p: r(0.0, 0.3),
        cl_p: r(0.2, 0.8),
        cn_p: r(0.0, 0.1),
        cy_r: r(0.0, 0.5),
        cl_r: r(0.0, 0.3),
        cn_r: r(0.01, 0.3),
        cy_betadot: r(0.0, 0.3),
        cl_betadot: r(0.0, 0.1),
        cn_betadot: r(0.0, 0.1),
        controls,
        absent_optional: vec![],
    };
    Case {
        dir: Default::default(),
        name: format!("random-{seed}"),
        flight,
        reference,
        modes: rigid_modes_from_mass(&mass),
        mass: Some(mass),
        derivatives: Some(d),
        surfaces: (0..n_surf).map(|j| format!("s{j}")).collect(),
        derivatives_only: true,
        structure: None,
        aero: None,
        sensors: Vec::new(),
        thrust: None,
        content_hash: String::new(),
    }
}

#[test]
fn random_derivative_sets_closed_form_identity() {
    let mut worst = 0.0f64;
    for seed in 0..200 {
        let case = random_case(seed);
        let c = compare(&case);
        assert!(c.max < TOL, "seed {seed}: {c:?}");
        // The random sets exercise every optional term.
        let d = case.derivatives.as_ref().unwrap();
        assert!(d.cl_alphadot != 0.0 && case.mass.as_ref().unwrap().ixz != 0.0);
        assert!(case.flight.theta0_rad != 0.0 && case.flight.gamma0_rad() != 0.0);
        worst = worst.max(c.max);
    }
    eprintln!("random derivative sets (200): worst closed-form max relative difference {worst:.3e}");
}

/// A wrong sign in any one derivative term must break the identity: the test can fail.
#[test]
fn identity_detects_a_perturbed_term() {
    let case = random_case(7);
    let asm = unified::assemble_flight_dynamics(&case).unwrap();
    let rec = recover::recover(&asm).unwrap();
    let m = case.mass.as_ref().unwrap();
    let mut d = case.derivatives.clone().unwrap();
    d.cm_alphadot *= 1.0 + 1e-6;
    let long = closed_form::longitudinal(&d, &case.flight, &case.reference, m);
    let lat = closed_form::lateral(&d, &case.flight, &case.reference, m);
    let c = recover::compare(&rec, &long, &lat);
    assert!(c.a_long > 1e-8, "{c:?}");
    let mut d2 = case.derivatives.clone().unwrap();
    d2.cn_betadot = -d2.cn_betadot;
    let lat2 = closed_form::lateral(&d2, &case.flight, &case.reference, m);
    let c2 = recover::compare(&rec, &long, &lat2);
    assert!(c2.a_lat > 1e-6, "{c2:?}");
}

/// Derivatives-only flight dynamics has exactly four zero roots (x, z, y, ψ) and the δ̈
/// columns of B vanish (no inertial coupling in a derivatives model).
#[test]
fn derivative_model_structure() {
    let case = random_case(11);
    let asm = unified::assemble_flight_dynamics(&case).unwrap();
    let roots = aeroplant::analysis::named_roots(&asm).unwrap();
    let zeros: Vec<_> = roots.iter().filter(|r| aeroplant::analysis::is_zero_mode(&r.mode)).collect();
    assert_eq!(zeros.len(), 4, "{roots:#?}");
    let nc = case.surfaces.len();
    let b = &asm.model.b;
    assert!(b.columns(2 * nc, nc).iter().all(|&x| x == 0.0));
}
