//! Flutter and divergence sweeps (`analysis::flutter`, `aeroplant flutter`):
//! - a 2-DOF typical section with quasi-steady aerodynamics, whose flutter speed (Routh–Hurwitz
//!   bisection on the characteristic quartic) and divergence speed (det(K − q A0) = 0) are
//!   computed independently here, against the state-space and p-k sweeps, in a velocity and a
//!   fixed-Mach (density) sweep;
//! - mode tracking through an exact frequency crossing (labels follow the eigenvectors);
//! - bah_plane (NASTRAN SOL 145 QHH): p-k against NASTRAN's own PK summary, the RFA state space
//!   (Roger and minimum-state) against p-k, and p-k on the fitted RFA against the state space;
//! - the CLI: JSON shape, root-locus PNG, and the one-line error for a bad `--speeds`.
use std::path::{Path, PathBuf};
use std::process::Command;

use aeroplant::analysis::flutter::{self, CrossingKind, FlutterResult, PkModel, PkOptions, SweepKind, TrackOptions};
use aeroplant::cli::model_args;
use aeroplant::model::{Case, FlightCondition, Mode, ModeKind, Reference};
use aeroplant::rfa::{FitOptions, GafTable, LagRule};
use aeroplant::unified::aeroelastic::{self, AssemblyOptions, CaseMatrices, MachTable};
use aeroplant::unified::{Scenario, Structure};
use nalgebra::{Complex, DMatrix};

const RHO: f64 = 1.225;

/// A case of elastic modes only, built in code.
fn case(names: &[&str], b: f64) -> Case {
    Case {
        dir: PathBuf::from("."),
        name: "test".into(),
        flight: FlightCondition {
            v: 50.0,
            rho: RHO,
            mach: 0.1,
            g: 9.80665,
            alpha0_rad: 0.0,
            theta0_rad: 0.0,
            altitude_m: None,
        },
        reference: Reference { s: None, c_ref: 2.0 * b, b_semichord: b, b_span: None },
        mass: None,
        derivatives: None,
        modes: names
            .iter()
            .map(|n| Mode {
                name: n.to_string(),
                kind: ModeKind::Elastic,
                freq_hz: 1.0,
                generalized_mass: 1.0,
                damping_zeta: None,
            })
            .collect(),
        surfaces: vec![],
        derivatives_only: false,
        structure: None,
        aero: None,
        sensors: Vec::new(),
        thrust: None,
        content_hash: String::new(),
    }
}

/// Quasi-steady Q(ik) = A0 + ik A1 − k² A2 tabulated at k = 0, dk, …, k_max.
fn matrices(
    m: &DMatrix<f64>,
    c: &DMatrix<f64>,
    k: &DMatrix<f64>,
    a: [&DMatrix<f64>; 3],
    dk: f64,
    k_max: f64,
) -> CaseMatrices {
    let n = m.nrows();
    let ks: Vec<f64> = (0..=((k_max / dk).round() as usize)).map(|i| i as f64 * dk).collect();
    let q = ks
        .iter()
        .map(|&kk| {
            DMatrix::from_fn(n, n, |i, j| Complex::new(a[0][(i, j)] - kk * kk * a[2][(i, j)], kk * a[1][(i, j)]))
        })
        .collect();
    CaseMatrices {
        structure: Structure {
            m: m.clone(),
            c: c.clone(),
            k: k.clone(),
            m_c: DMatrix::zeros(n, 0),
            sensors: Vec::new(),
        },
        gusts: Vec::new(),
        aero: vec![MachTable { label: "aero".into(), mach: 0.1, table: GafTable::new(ks, q).unwrap() }],
        structure_file: PathBuf::new(),
        aero_file: PathBuf::new(),
    }
}

/// Typical section (Bisplinghoff/Fung notation): ξ = [h (down), α (nose up)], semi-chord b,
/// elastic axis at a·b aft of mid-chord, c.g. x_α·b aft of the elastic axis, quasi-steady lift
/// L = 2πρV²b (α + ḣ/V + (½ − a) b α̇ / V) at the quarter chord plus the non-circulatory apparent
/// mass and pitch damping, in the internal sign (force = +q Q ξ, p = s b / V).
struct Section {
    b: f64,
    m: DMatrix<f64>,
    k: DMatrix<f64>,
    a0: DMatrix<f64>,
    a1: DMatrix<f64>,
    a2: DMatrix<f64>,
}

fn section(mass: f64, a: f64, x_a: f64, r2: f64, f_h: f64, f_a: f64) -> Section {
    let b = 1.0;
    let pi = std::f64::consts::PI;
    let (wh, wa) = (2.0 * pi * f_h, 2.0 * pi * f_a);
    let m = DMatrix::from_row_slice(2, 2, &[mass, mass * x_a * b, mass * x_a * b, mass * r2 * b * b]);
    let k = DMatrix::from_row_slice(2, 2, &[mass * wh * wh, 0.0, 0.0, mass * r2 * b * b * wa * wa]);
    let e = 0.5 + a;
    let a0 = DMatrix::from_row_slice(2, 2, &[0.0, -4.0 * pi * b, 0.0, 4.0 * pi * b * b * e]);
    let a1 = DMatrix::from_row_slice(
        2,
        2,
        &[
            -4.0 * pi,
            -4.0 * pi * b * (0.5 - a),
            4.0 * pi * b * e,
            4.0 * pi * b * b * e * (0.5 - a) - 2.0 * pi * b * b * (0.5 - a),
        ],
    );
    let a2 = DMatrix::from_row_slice(
        2,
        2,
        &[-2.0 * pi, 2.0 * pi * a * b, 2.0 * pi * a * b, -2.0 * pi * b * b * (0.125 + a * a)],
    );
    Section { b, m, k, a0, a1, a2 }
}

/// Coefficients a0..a4 of det(M̄ s² + C̄ s + K̄) of the section at V (C = 0).
fn char_poly(s: &Section, v: f64) -> [f64; 5] {
    let q = 0.5 * RHO * v * v;
    let bv = s.b / v;
    let mb = &s.m - &s.a2 * (q * bv * bv);
    let cb = -&s.a1 * (q * bv);
    let kb = &s.k - &s.a0 * q;
    // (m11 s² + c11 s + k11)(m22 s² + c22 s + k22) − (m12 s² + c12 s + k12)(m21 s² + c21 s + k21)
    let p = |i: usize, j: usize| [kb[(i, j)], cb[(i, j)], mb[(i, j)]];
    let mul = |x: [f64; 3], y: [f64; 3]| {
        let mut r = [0.0; 5];
        for i in 0..3 {
            for j in 0..3 {
                r[i + j] += x[i] * y[j];
            }
        }
        r
    };
    let d1 = mul(p(0, 0), p(1, 1));
    let d2 = mul(p(0, 1), p(1, 0));
    [d1[0] - d2[0], d1[1] - d2[1], d1[2] - d2[2], d1[3] - d2[3], d1[4] - d2[4]]
}

/// Hurwitz determinant Δ3 = a3 a2 a1 − a1² a4 − a3² a0 (the quartic is stable iff all a_i > 0
/// and Δ3 > 0).
fn hurwitz(a: &[f64; 5]) -> f64 {
    a[3] * a[2] * a[1] - a[1] * a[1] * a[4] - a[3] * a[3] * a[0]
}

/// First V in [lo, hi] where the Hurwitz determinant turns negative (bisection), and the
/// flutter frequency ω² = a1/a3 there.
fn routh_flutter(s: &Section, lo: f64, hi: f64) -> (f64, f64) {
    let n = 400;
    let mut prev = lo;
    assert!(hurwitz(&char_poly(s, lo)) > 0.0, "unstable at the lower bound");
    for i in 1..=n {
        let v = lo + (hi - lo) * i as f64 / n as f64;
        if hurwitz(&char_poly(s, v)) < 0.0 {
            let (mut a, mut b) = (prev, v);
            for _ in 0..100 {
                let m = 0.5 * (a + b);
                if hurwitz(&char_poly(s, m)) > 0.0 {
                    a = m;
                } else {
                    b = m;
                }
            }
            let c = char_poly(s, a);
            return (a, (c[1] / c[3]).sqrt() / (2.0 * std::f64::consts::PI));
        }
        prev = v;
    }
    panic!("no flutter in [{lo}, {hi}]");
}

fn section_case_and_mats(s: &Section) -> (Case, CaseMatrices) {
    let c = DMatrix::zeros(2, 2);
    (case(&["h", "alpha"], s.b), matrices(&s.m, &c, &s.k, [&s.a0, &s.a1, &s.a2], 0.005, 2.0))
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| a + (b - a) * i as f64 / (n - 1) as f64).collect()
}

/// State-space (quasi-steady scenario: the lag-free fit reproduces A0 + A1 p + A2 p² exactly)
/// and p-k sweeps of a case.
fn both(case: &Case, mats: &CaseMatrices, kind: SweepKind, values: &[f64]) -> (FlutterResult, FlutterResult) {
    let opts = AssemblyOptions {
        scenario: Scenario::QuasiSteadyAeroelastic,
        fit: FitOptions::default(),
        ..Default::default()
    };
    let prep = aeroelastic::prepare(case, mats, &opts).unwrap();
    assert!(prep.report.max_error < 1e-9, "quasi-steady data must be fitted exactly: {}", prep.report.max_error);
    let pts = flutter::sweep_points(&kind, values).unwrap();
    let ss = flutter::state_space_sweep(case, &prep, kind, &pts, &TrackOptions::default(), &mut || {}).unwrap();
    let pk_model = PkModel::from_case(case, mats, &prep.mode_idx, 0).unwrap();
    let pk = flutter::pk_sweep(&pk_model, kind, &pts, &PkOptions::default(), &mut || {}).unwrap();
    (ss, pk)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn quasi_steady_section_flutter_matches_routh_hurwitz() {
    let s = section(50.0, -0.3, 0.2, 0.25, 2.0, 5.0);
    let (vf, ff) = routh_flutter(&s, 10.0, 200.0);
    let (case, mats) = section_case_and_mats(&s);
    let (ss, pk) = both(&case, &mats, SweepKind::Velocity { rho: RHO }, &linspace(20.0, 80.0, 121));
    for r in [&ss, &pk] {
        let c = r
            .first(CrossingKind::Flutter)
            .unwrap_or_else(|| panic!("{}: no flutter crossing: {:?}", r.method, r.crossings));
        // 0.5 m/s grid, linear interpolation of Re λ between the bracketing points (observed 7e-5).
        assert!(rel(c.speed, vf) < 3e-4, "{}: V_F = {} vs Routh-Hurwitz {vf}", r.method, c.speed);
        assert!(rel(c.frequency_hz, ff) < 3e-4, "{}: f_F = {} vs {ff}", r.method, c.frequency_hz);
        assert!(rel(c.dynamic_pressure, 0.5 * RHO * c.speed * c.speed) < 1e-12);
        assert!(r.warnings.iter().all(|w| !w.contains("unstable at its first point")), "{:?}", r.warnings);
    }
    // p-k at Re λ = 0 is the flutter determinant itself: the two methods agree closely.
    let (a, b) = (ss.first(CrossingKind::Flutter).unwrap(), pk.first(CrossingKind::Flutter).unwrap());
    assert!(rel(a.speed, b.speed) < 5e-4, "state-space {} vs p-k {}", a.speed, b.speed);
}

#[test]
fn quasi_steady_section_divergence_matches_closed_form() {
    // c.g. ahead of the elastic axis: no flutter, divergence at q_D = K_α / (4π b² (½ + a)).
    let s = section(50.0, -0.3, -0.1, 0.25, 2.0, 5.0);
    let q_d = s.k[(1, 1)] / s.a0[(1, 1)];
    let v_d = (2.0 * q_d / RHO).sqrt();
    for v in linspace(10.0, 0.999 * v_d, 50) {
        let c = char_poly(&s, v);
        assert!(c.iter().all(|x| *x > 0.0) && hurwitz(&c) > 0.0, "the test section must be stable below V_D (V = {v})");
    }
    let (case, mats) = section_case_and_mats(&s);
    let (ss, pk) = both(&case, &mats, SweepKind::Velocity { rho: RHO }, &linspace(40.0, 120.0, 81));
    for r in [&ss, &pk] {
        assert!(r.first(CrossingKind::Flutter).is_none_or(|c| c.speed > v_d), "{}: {:?}", r.method, r.crossings);
        let c = r
            .first(CrossingKind::Divergence)
            .unwrap_or_else(|| panic!("{}: no divergence: {:?}", r.method, r.crossings));
        assert!(rel(c.speed, v_d) < 2e-3, "{}: V_D = {} vs closed form {v_d}", r.method, c.speed);
        assert!(rel(c.dynamic_pressure, q_d) < 4e-3, "{}: q_D = {} vs {q_d}", r.method, c.dynamic_pressure);
        assert_eq!(c.frequency_hz, 0.0);
    }
}

#[test]
fn fixed_mach_density_sweep_finds_the_same_flutter_point() {
    let s = section(50.0, -0.3, 0.2, 0.25, 2.0, 5.0);
    let (vf, _) = routh_flutter(&s, 10.0, 200.0);
    let (case, mats) = section_case_and_mats(&s);
    // True speed fixed at V_F; equivalent airspeeds at ρ_ref = RHO: flutter at EAS = V_F, ρ = RHO.
    let kind = SweepKind::FixedMach { v: vf, rho_ref: RHO };
    let (ss, pk) = both(&case, &mats, kind, &linspace(20.0, 80.0, 121));
    for r in [&ss, &pk] {
        assert!(r.sweep.iter().all(|p| p.speed == vf));
        let c = r.first(CrossingKind::Flutter).unwrap_or_else(|| panic!("{}: no flutter: {:?}", r.method, r.crossings));
        assert!(rel(c.eas, vf) < 1e-3, "{}: EAS_F = {} vs {vf}", r.method, c.eas);
        assert!(rel(c.density, RHO) < 2e-3, "{}: rho_F = {}", r.method, c.density);
        assert!(rel(c.dynamic_pressure, 0.5 * RHO * vf * vf) < 2e-3);
        assert_eq!(c.speed, vf);
    }
}

#[test]
fn tracking_keeps_labels_through_a_frequency_crossing() {
    // Two uncoupled modes: m1 at 3 Hz, m2 softened by A0 from 5 Hz to 1 Hz over the sweep. Their
    // frequencies cross near V = 82 m/s; ordering roots by frequency would swap the labels.
    let tp = 2.0 * std::f64::consts::PI;
    let m = DMatrix::identity(2, 2);
    let k = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![(tp * 3.0).powi(2), (tp * 5.0).powi(2)]));
    let q_end = 0.5 * RHO * 100.0 * 100.0;
    let a0 = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, ((tp * 5.0).powi(2) - tp * tp) / q_end]));
    let a1 = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-0.02, -0.02]));
    let a2 = DMatrix::zeros(2, 2);
    let case = case(&["m1", "m2"], 1.0);
    let mats = matrices(&m, &DMatrix::zeros(2, 2), &k, [&a0, &a1, &a2], 0.01, 2.0);
    let (ss, pk) = both(&case, &mats, SweepKind::Velocity { rho: RHO }, &linspace(10.0, 100.0, 46));
    for r in [&ss, &pk] {
        let f = |i: usize, name: &str| r.sweep[i].branches.iter().find(|b| b.mode == name).unwrap().freq_hz;
        let last = r.sweep.len() - 1;
        assert!(f(0, "elastic:m1") < f(0, "elastic:m2"), "{}: m1 below m2 at the start", r.method);
        assert!(f(last, "elastic:m1") > f(last, "elastic:m2"), "{}: m1 above m2 at the end", r.method);
        assert!(
            (f(last, "elastic:m1") - 3.0).abs() < 0.05,
            "{}: m1 stays at 3 Hz: {}",
            r.method,
            f(last, "elastic:m1")
        );
        assert!(
            (f(last, "elastic:m2") - 1.0).abs() < 0.05,
            "{}: m2 ends near 1 Hz: {}",
            r.method,
            f(last, "elastic:m2")
        );
        for b in &r.branches {
            assert!(b.min_mac > 0.99 && b.missing_points == 0, "{}: {b:?}", r.method);
        }
        assert!(r.crossings.is_empty(), "{}: {:?}", r.method, r.crossings);
    }
}

#[test]
fn hungarian_and_mac() {
    // maximise the total MAC: the optimum is not the row-wise greedy choice
    let cost = DMatrix::from_row_slice(3, 3, &[0.1, 0.2, 0.9, 0.15, 0.9, 0.9, 0.9, 0.3, 0.35]);
    assert_eq!(flutter::hungarian(&cost), vec![Some(1), Some(0), Some(2)]);
    // more rows than columns: one row unassigned
    let cost = DMatrix::from_row_slice(3, 2, &[0.0, 1.0, 1.0, 0.0, 0.5, 0.5]);
    assert_eq!(flutter::hungarian(&cost), vec![Some(0), Some(1), None]);
    let a = nalgebra::DVector::from_vec(vec![Complex::new(1.0, 0.0), Complex::new(0.0, 2.0)]);
    let b = a.map(|z| z * Complex::new(0.0, 3.0));
    assert!((flutter::mac(&a, &b) - 1.0).abs() < 1e-14);
}

fn bah_plane() -> model_args::Loaded {
    model_args::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/bah_plane")).unwrap()
}

/// NASTRAN's own SOL 145 PK result for this deck (pyNastran `models/aero/bah_plane/
/// bah_plane_qhh.f06`, subcase 2, point 4): Re λ = −0.014870 at V = 392.069 m/s and +0.094453 at
/// 406.552 m/s, frequencies 3.18178 and 3.15675 Hz; linear interpolation gives the values below.
const NASTRAN_VF: f64 = 394.04;
const NASTRAN_FF: f64 = 3.1784;

/// The bah_plane fit used for the state space: Roger (ZAERO rule, 4 lags) or minimum-state
/// (8 states) over the tabulated k <= 2 with per-k weights 1/max(k, 0.1). Over the full table
/// (k to 10) the high-k values dominate the per-element normalisation and the low-k fit of the
/// rigid rows has the wrong sign of Im Q (spurious instabilities); see the module report.
fn bah_prep(case: &Case, mats: &CaseMatrices, min_state: bool) -> aeroelastic::Prepared {
    let mut m = mats.clone();
    let t = &mats.aero[0].table;
    let n = t.k.iter().filter(|&&k| k <= 2.0).count();
    m.aero[0].table = GafTable { k: t.k[..n].to_vec(), q: t.q[..n].to_vec() };
    let mut fit = if min_state { FitOptions::minimum_state(8) } else { FitOptions::roger(LagRule::Zaero { n: 4 }) };
    fit.weights = Some(m.aero[0].table.k.iter().map(|&k| 1.0 / k.max(0.1)).collect());
    aeroelastic::prepare(case, &m, &AssemblyOptions { fit, physics: None, ..Default::default() }).unwrap()
}

#[test]
fn bah_plane_pk_state_space_and_nastran_agree() {
    let l = bah_plane();
    let mats = l.matrices.as_ref().unwrap();
    let kind = SweepKind::Velocity { rho: 1.225 };
    // NASTRAN's FLFACT: 30 speeds from 30 to 450 m/s.
    let pts = flutter::sweep_points(&kind, &linspace(30.0, 450.0, 30)).unwrap();
    let prep = bah_prep(&l.case, mats, false);
    let pk_model = PkModel::from_case(&l.case, mats, &prep.mode_idx, 0).unwrap();
    let pk = flutter::pk_sweep(&pk_model, kind, &pts, &PkOptions::default(), &mut || {}).unwrap();
    let f_pk = pk.first(CrossingKind::Flutter).unwrap_or_else(|| panic!("p-k: no flutter: {:?}", pk.crossings));
    assert_eq!(f_pk.mode, "elastic:E02");
    assert!(f_pk.speed > 30.0 && f_pk.speed < 450.0);
    // Same table, same method, same speeds: only the k interpolation of Q differs (NASTRAN 2008
    // interpolates each term with its own scheme; ours is linear) -> agreement to 0.5 %.
    assert!(rel(f_pk.speed, NASTRAN_VF) < 5e-3, "p-k V_F = {} vs NASTRAN {NASTRAN_VF}", f_pk.speed);
    assert!(rel(f_pk.frequency_hz, NASTRAN_FF) < 5e-3, "p-k f_F = {} vs NASTRAN {NASTRAN_FF}", f_pk.frequency_hz);

    println!("p-k (table): V_F = {:.2} m/s, f_F = {:.4} Hz", f_pk.speed, f_pk.frequency_hz);
    // The state-space checks on the README's 15 speeds (30, 60, ..., 450) to keep debug runs short.
    let pts = flutter::sweep_points(&kind, &linspace(30.0, 450.0, 15)).unwrap();
    for min_state in [false, true] {
        let prep = if min_state { bah_prep(&l.case, mats, true) } else { prep.clone() };
        let ss = flutter::state_space_sweep(&l.case, &prep, kind, &pts, &TrackOptions::default(), &mut || {}).unwrap();
        // The E02 flutter. (The Roger fit also puts a spurious short-period (0.56 Hz) rigid-body
        // instability near 319 m/s: p-k on the same fitted Q finds it too, p-k on the table and
        // NASTRAN do not, so it is the fit's low-k error on the rigid rows, not the method.)
        let e02 = |r: &FlutterResult| {
            r.crossings.iter().find(|c| c.kind == CrossingKind::Flutter && c.mode == "elastic:E02").cloned()
        };
        let f_ss = e02(&ss).unwrap_or_else(|| panic!("state space: no E02 flutter: {:?}", ss.crossings));
        // The fitted RFA differs from the table by its fit error (about 0.4 % of the element
        // scale near k = 0.1, more at the rigid rows): observed 1.0 % (minimum-state) and 1.5 %
        // (Roger) on V_F. These fits are set by hand; the default fit is held to 0.5 % in
        // tests/fit_default.rs. 3 % is the bound here.
        assert!(
            rel(f_ss.speed, f_pk.speed) < 0.03,
            "{}: V_F = {} vs p-k {}",
            prep.report.method,
            f_ss.speed,
            f_pk.speed
        );
        assert!(
            rel(f_ss.frequency_hz, f_pk.frequency_hz) < 0.03,
            "{}: f_F = {} vs p-k {}",
            prep.report.method,
            f_ss.frequency_hz,
            f_pk.frequency_hz
        );
        // p-k on the *fitted* Q solves the same flutter determinant as the state space (at
        // Re λ = 0 the p-k approximation is exact): the methods agree to the sweep interpolation.
        let pkr = flutter::pk_sweep(
            &PkModel::from_rfa(&l.case, &prep).unwrap(),
            kind,
            &pts,
            &PkOptions::default(),
            &mut || {},
        )
        .unwrap();
        let f_pkr = e02(&pkr).unwrap_or_else(|| panic!("p-k on the RFA: no E02 flutter: {:?}", pkr.crossings));
        println!(
            "{}: state space V_F = {:.2} m/s f_F = {:.4} Hz; p-k on the RFA V_F = {:.2} f_F = {:.4}",
            prep.report.method, f_ss.speed, f_ss.frequency_hz, f_pkr.speed, f_pkr.frequency_hz
        );
        assert!(
            rel(f_ss.speed, f_pkr.speed) < 2e-3,
            "{}: state space {} vs p-k on the RFA {}",
            prep.report.method,
            f_ss.speed,
            f_pkr.speed
        );
        assert!(rel(f_ss.frequency_hz, f_pkr.frequency_hz) < 2e-3);
    }
}

fn aeroplant(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_aeroplant")).arg("flutter").args(args).output().unwrap()
}

fn bah_dir() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/bah_plane").display().to_string()
}

#[test]
fn cli_json_shape_and_root_locus_png() {
    let png = Path::new(env!("CARGO_TARGET_TMPDIR")).join("flutter_root_locus.png");
    let _ = std::fs::remove_file(&png);
    let out =
        aeroplant(&[&bah_dir(), "--speeds", "360:450:4", "--method", "pk", "--json", "--plot", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        out.stderr.is_empty(),
        "no progress bar when stderr is not a terminal: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["method"], "pk");
    let cr = v["crossings"].as_array().unwrap();
    assert!(!cr.is_empty());
    for c in cr {
        assert!(
            c["mode"].is_string()
                && c["speed"].is_f64()
                && c["frequency_hz"].is_f64()
                && c["dynamic_pressure"].is_f64()
        );
        assert!(c["kind"] == "flutter" || c["kind"] == "divergence");
    }
    let sweep = v["sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), 4);
    assert_eq!(sweep[0]["speed"], 360.0);
    for p in sweep {
        assert!(p["speed"].is_f64() && p["dynamic_pressure"].is_f64());
        let br = p["branches"].as_array().unwrap();
        assert_eq!(br.len(), 10);
        for b in br {
            assert!(b["mode"].is_string() && b["re"].is_f64() && b["im"].is_f64() && b["freq_hz"].is_f64());
            assert!(b["zeta"].is_f64() || b["zeta"].is_null());
        }
    }
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn cli_text_state_space() {
    let out = aeroplant(&[&bah_dir(), "--speeds", "30:450:4", "--fit-k-max", "2", "--fit-low-k-weight", "0.1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(s.contains("method state-space (aeroelastic, roger fit"), "{s}");
    assert!(s.contains("crossings:") && s.contains("flutter") && s.contains("elastic:E02"), "{s}");
}

#[test]
fn cli_bad_speeds_is_one_line_exit_2() {
    for bad in ["30:450", "a:b:c", "450:30:10", "30:450:1", "0:450:10", "30:450:x"] {
        let out = aeroplant(&[&bah_dir(), "--speeds", bad]);
        assert_eq!(out.status.code(), Some(2), "--speeds {bad}");
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "one line for --speeds {bad}: {err}");
        assert!(err.contains("--speeds"), "{err}");
        assert!(out.stdout.is_empty());
    }
}
