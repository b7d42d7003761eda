//! The default fit (physics-chosen range, weights and lags, lag count chosen by the gate) gives
//! the right state space without any fit option:
//! - state-space flutter speed within 0.5 % and frequency within 1 % of p-k on the tabulated Q,
//!   for a real NASTRAN QHH run (bah_plane, k to 10), the bundled male-uav model, and
//!   nondimensional typical sections (R.T. Jones' aerodynamics, exact Theodorsen with k to 2 and
//!   to 6; elastic-only, g = 0), and the Goland cantilever wing (four Rayleigh–Ritz modes, strip
//!   theory with exact Theodorsen, SI units, elastic-only);
//! - Jones' aerodynamics are exactly of Roger form with two lags: the default finds them;
//! - quasi-steady scenarios are the low-frequency expansion: the male-uav phugoid with 1 and 6
//!   elastic modes stays within a few per cent of the rigid one;
//! - the gate's figures reach the artifact, and `--strict` refuses a model above its thresholds.
use std::path::{Path, PathBuf};
use std::process::Command;

use aeroplant::analysis::flutter::{CrossingKind, FlutterResult};
use aeroplant::cli::flutter::{run_sweep, FlutterArgs};
use aeroplant::cli::model_args::ModelArgs;
use aeroplant::spec::{self, ModelOptions};
use aeroplant::unified::aeroelastic::ElasticSelection;
use aeroplant::unified::Scenario;

fn dir(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn sweep(case: &str, speeds: &str, method: &str, model: ModelArgs) -> (FlutterResult, serde_json::Value) {
    let args = FlutterArgs {
        case_dir: dir(case),
        speeds: speeds.into(),
        density: None,
        fixed_mach: false,
        true_speed: None,
        method: method.into(),
        json: true,
        plot: None,
        min_mac: 0.2,
        model,
    };
    run_sweep(&args).unwrap_or_else(|e| panic!("{case} {method}: {e:#}"))
}

/// First elastic flutter crossing (speed, frequency).
fn flutter(r: &FlutterResult) -> (f64, f64, String) {
    let c = r
        .crossings
        .iter()
        .filter(|c| c.kind == CrossingKind::Flutter && c.mode.starts_with("elastic:"))
        .min_by(|a, b| a.speed.total_cmp(&b.speed))
        .unwrap_or_else(|| panic!("{}: no elastic flutter: {:?}", r.method, r.crossings));
    (c.speed, c.frequency_hz, c.mode.clone())
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// State space with the default fit against p-k on the table.
fn default_matches_pk(case: &str, speeds: &str) -> serde_json::Value {
    let (pk, _) = sweep(case, speeds, "pk", ModelArgs::default());
    let (ss, setup) = sweep(case, speeds, "state-space", ModelArgs::default());
    let (vp, fp, mp) = flutter(&pk);
    let (vs, fs, ms) = flutter(&ss);
    println!("{case}: p-k {mp} V = {vp:.5} f = {fp:.6}; state space {ms} V = {vs:.5} ({:+.3} %) f = {fs:.6} ({:+.3} %); fit {}; gate {}",
        100.0 * (vs - vp) / vp, 100.0 * (fs - fp) / fp, setup["fit"]["lag_roots"], setup["gate"]["root_error_max"]);
    assert_eq!(mp, ms, "{case}: the same mode flutters");
    assert!(rel(vs, vp) < 5e-3, "{case}: state-space V_F {vs} vs p-k {vp}");
    assert!(rel(fs, fp) < 1e-2, "{case}: state-space f_F {fs} vs p-k {fp}");
    // The gate saw the same: its crossing (p-k on the fit vs p-k on the table) within 0.5 %.
    let ce = setup["gate"]["crossing_error"].as_f64().expect("a crossing inside the sweep");
    assert!(ce < 5e-3, "{case}: gate crossing error {ce}");
    setup
}

#[test]
fn bah_plane_default_state_space_flutter_matches_pk() {
    // NASTRAN's FLFACT speeds; the table runs to k = 10, so the physics range is all of it.
    let setup = default_matches_pk("config/cases/bah_plane", "30:450:30");
    assert_eq!(setup["fit"]["choices"]["k_fit_max"].as_f64(), Some(10.0));
}

#[test]
fn male_uav_default_state_space_flutter_matches_pk() {
    default_matches_pk("config/cases/male-uav", "50:100:11");
}

#[test]
fn typical_sections_default_state_space_flutter_matches_pk() {
    for case in ["typical_section_jones", "typical_section_theodorsen", "typical_section_theodorsen_k6"] {
        default_matches_pk(&format!("tests/fixtures/cases/{case}"), "0.5:4:36");
    }
}

/// The Goland wing (`tools/cases/goland_wing.py`): the default state space against p-k, and p-k
/// against the flutter determinant of the case's own analytic strip-theory Q (the generator's
/// `--check`: 136.9496 m/s, 70.0176 rad/s; p-k reads the table linearly in k and interpolates
/// between sweep points 2 m/s apart: 1e-3) and against Goland's published 137.2 m/s and
/// 70.7 rad/s (his modal solution; the literature quotes 135.6–137.2 m/s and 69.7–70.7 rad/s
/// for this model, hence 1 % and 1.5 %).
#[test]
fn goland_wing_default_state_space_flutter_matches_pk_and_the_literature() {
    let case = "tests/fixtures/cases/goland_wing";
    let setup = default_matches_pk(case, "50:200:76");
    assert_eq!(setup["gate"]["passed"], true, "gate: {}", setup["gate"]);
    let (pk, _) = sweep(case, "50:200:76", "pk", ModelArgs::default());
    let (v, f, mode) = flutter(&pk);
    let omega = 2.0 * std::f64::consts::PI * f;
    assert_eq!(mode, "elastic:T1");
    assert!(rel(v, 136.9496) < 1e-3 && rel(omega, 70.0176) < 1e-3, "p-k {v} m/s {omega} rad/s vs the determinant");
    assert!(rel(v, 137.2) < 0.01 && rel(omega, 70.7) < 0.015, "p-k {v} m/s {omega} rad/s vs Goland 1945");
}

#[test]
fn jones_aerodynamics_are_fitted_exactly_with_their_two_lags() {
    let l = spec::load(&dir("tests/fixtures/cases/typical_section_jones")).unwrap();
    let s = ModelOptions::scenario("aeroelastic").validate().unwrap();
    let b = spec::build(&l, &s).unwrap();
    let rep = b.result.report.as_ref().unwrap();
    let mut g = rep.lag_roots.clone();
    g.sort_by(f64::total_cmp);
    assert_eq!(g.len(), 2, "two lags: {g:?}");
    assert!((g[0] - 0.0455).abs() < 1e-6 && (g[1] - 0.3).abs() < 1e-6, "{g:?}");
    // Fit error of an exact model: rounding of the 17-digit table.
    let ph = b.result.physics.as_ref().unwrap();
    assert!(ph.max_k_error_in_range < 1e-12, "{}", ph.max_k_error_in_range);
    // g = 0, no rigid-body modes: the model assembles and its gate passes.
    assert_eq!(l.case.flight.g, 0.0);
    assert!(b.gate.as_ref().unwrap().passed, "{}", b.gate.as_ref().unwrap().summary());
}

#[test]
fn quasi_steady_phugoid_stays_near_the_rigid_one() {
    let l = spec::load(&dir("config/cases/male-uav")).unwrap();
    let s = ModelOptions::default().validate().unwrap();
    let phugoid = |sc: Scenario, sel: ElasticSelection| {
        let b = spec::build_with(&l, &s, sc, sel).unwrap();
        let roots = aeroplant::analysis::named_roots(&b.result.assembled).unwrap();
        let r = roots.iter().find(|r| r.mode == "phugoid" && r.im > 0.0).expect("a phugoid");
        nalgebra::Complex::new(r.re, r.im)
    };
    let rigid = phugoid(Scenario::FlightDynamics, ElasticSelection::All);
    for n in [1, 6] {
        let p = phugoid(Scenario::QuasiSteadyAeroelastic, ElasticSelection::FirstN(n));
        let d = (p - rigid).norm() / rigid.norm();
        let zeta = |z: nalgebra::Complex<f64>| -z.re / z.norm();
        println!(
            "phugoid, {n} elastic: {p} (zeta {:.4}) vs rigid {rigid} (zeta {:.4}): {:.2} %",
            zeta(p),
            zeta(rigid),
            100.0 * d
        );
        assert!(d < 0.03, "{n} elastic modes: quasi-steady phugoid {p} vs rigid {rigid}");
        assert!(zeta(p) > 0.0 && zeta(p) < 3.0 * zeta(rigid), "damping {} vs {}", zeta(p), zeta(rigid));
    }
}

fn aeroplant(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_aeroplant")).args(args).output().unwrap()
}

#[test]
fn artifact_carries_the_fit_choices_and_the_gate_and_strict_refuses() {
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fit_default");
    std::fs::create_dir_all(&tmp).unwrap();
    let out = tmp.join("ts.json");
    let case = dir("tests/fixtures/cases/typical_section_theodorsen");
    let o = aeroplant(&["assemble", case.to_str().unwrap(), "--scenario", "aeroelastic", "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("fit range: k <= ") && text.contains("fit gate: root error"), "{text}");
    let a = aeroplant::artifact::ModelArtifact::read(&out).unwrap();
    let ch = a.provenance.fit_choices.as_ref().expect("fit choices stored");
    assert!(ch.k_fit_max > 0.0 && !ch.candidates.is_empty() && ch.chosen_n_lags.is_some());
    let g = a.provenance.gate.as_ref().expect("gate stored");
    assert!(g.passed && g.root_error_max < 0.01, "{}", g.summary());
    // The Info summary the plant sends.
    let f = aeroplant::daemon::fit_summary(&a).expect("a fit");
    assert_eq!(f.gate_passed, Some(true));
    assert_eq!(f.lag_roots, a.provenance.lag_roots);
    // A fit forced onto roots far outside the data (one lag at γ = 50, nothing optimised):
    // the gate warns, and --strict refuses with one line naming the gate.
    let bad = [
        "assemble",
        case.to_str().unwrap(),
        "--scenario",
        "aeroelastic",
        "--lag-rule",
        "50",
        "-o",
        out.to_str().unwrap(),
    ];
    let o = aeroplant(&bad);
    assert!(o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("ABOVE the thresholds"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let mut strict = bad.to_vec();
    strict.push("--strict");
    let o = aeroplant(&strict);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: ") && err.contains("fit gate refused the model (--strict)"), "{err}");
}

#[test]
fn typical_section_with_g_zero_runs_analyze_and_flutter() {
    let case = dir("tests/fixtures/cases/typical_section_theodorsen");
    let o = aeroplant(&["analyze", case.to_str().unwrap(), "--scenario", "aeroelastic"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = aeroplant(&["flutter", case.to_str().unwrap(), "--speeds", "1:3:11"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("flutter     elastic:theta"));
}
