//! The nondimensional pitch–plunge typical section (tests/fixtures/cases/typical_section_*,
//! written by tools/cases/typical_section.py; parameters of Hodges & Pierce, *Introduction to
//! Structural Dynamics and Aeroelasticity*, 2nd ed., ch. 5: a = −1/5, e = −1/10, μ = 20,
//! r² = 6/25, σ = 2/5; b = 1, ω_θ = 1, so speeds are U/(bω_θ) and ω/ω_θ = 2π f) through
//! `aeroplant flutter --method pk --json`: the p-k flutter and divergence points of each case
//! against
//!
//! 1. the flutter determinant of the case's own aerodynamics (R.T. Jones' C(k) or exact
//!    Theodorsen), solved by the generator's `--check` on the analytic Q(ik), no table:
//!    tolerance 1e-4 relative. The p-k runs on the tabulated Q, interpolated linearly in k
//!    (Re and Im): the generator measures that interpolation error as at most 4.5e-5 (speed) and
//!    2.3e-5 (frequency) for these k grids; the crossing's linear interpolation between sweep points
//!    0.01 apart adds < 1e-5, and the constants are rounded to 6 digits (< 5e-6);
//! 2. the published flutter point, U_F/(bω_θ) = 2.165 and ω_F/ω_θ = 0.6545. Those numbers are
//!    for Peters' finite-state inflow with 6 states (the generator reproduces them with that
//!    model: 2.16542, 0.65452), not for either model of the cases, so the tolerance cannot be
//!    their printed precision (±0.0005, ±0.00005): it is the model difference, computed by the
//!    generator (Theodorsen +0.87 % / −0.84 %, Jones +0.25 % / −1.55 %), rounded up to 1 %
//!    (and 2 % for the Jones frequency);
//! 3. the divergence speed r √(μ/(1 + 2a)) = 2.8284 (closed form: Q(0) is the same in both
//!    models), from the wide sweep 0.5:4:71 (linear interpolation over 0.05: 1e-3).
//!
//! The k ≤ 6 variant must give the k ≤ 2 result: no sweep point needs k > 2.
//! Only p-k: the RFA state space of these cases is tested elsewhere.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

const PUBLISHED_SPEED: f64 = 2.165;
const PUBLISHED_OMEGA: f64 = 0.6545;
/// r √(μ / (1 + 2a)) with r² = 6/25, μ = 20, a = −1/5.
const DIVERGENCE_SPEED: f64 = 2.828_427_124_746_19;

/// (case directory, determinant speed, determinant ω/ω_θ, published-frequency tolerance)
const CASES: &[(&str, f64, f64, f64)] = &[
    ("typical_section_jones", 2.17036, 0.644334, 0.02),
    ("typical_section_theodorsen", 2.18391, 0.648984, 0.01),
    ("typical_section_theodorsen_k6", 2.18391, 0.648984, 0.01),
];

fn pk(case: &str, speeds: &str) -> Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = format!("tests/fixtures/cases/{case}");
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant"))
        .args(["flutter", &dir, "--speeds", speeds, "--method", "pk", "--json"])
        .current_dir(root)
        .output()
        .expect("run aeroplant");
    assert!(
        out.status.success(),
        "aeroplant flutter {dir} --speeds {speeds} --method pk failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("flutter --json output")
}

/// (speed, ω = 2π f) of every crossing of `kind`, in sweep order.
fn crossings(v: &Value, kind: &str) -> Vec<(f64, f64, String)> {
    v["crossings"]
        .as_array()
        .expect("crossings")
        .iter()
        .filter(|c| c["kind"] == kind)
        .map(|c| {
            (
                c["speed"].as_f64().unwrap(),
                2.0 * std::f64::consts::PI * c["frequency_hz"].as_f64().unwrap(),
                c["mode"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn pk_flutter_matches_the_determinant_and_the_published_point() {
    let mut fine = Vec::new();
    for &(case, speed, omega, omega_tol) in CASES {
        let v = pk(case, "2.0:2.4:41");
        // No evaluation above the table's k_max, no unconverged k iteration, no weak tracking.
        for w in v["warnings"].as_array().unwrap() {
            let w = w.as_str().unwrap_or("");
            assert!(!(w.contains("k_max") || w.contains("converge") || w.contains("MAC")), "{case}: {w}");
        }
        let fl = crossings(&v, "flutter");
        assert_eq!(fl.len(), 1, "{case}: one flutter crossing in 2.0..2.4, got {fl:?}");
        let (vf, wf, mode) = &fl[0];
        println!(
            "{case}: p-k flutter U = {vf:.6} (determinant {speed}, published {PUBLISHED_SPEED}), \
             omega = {wf:.6} (determinant {omega}, published {PUBLISHED_OMEGA}), mode {mode}"
        );
        assert!(rel(*vf, speed) < 1e-4, "{case}: flutter speed {vf} vs determinant {speed}");
        assert!(rel(*wf, omega) < 1e-4, "{case}: flutter frequency {wf} vs determinant {omega}");
        assert!(rel(*vf, PUBLISHED_SPEED) < 0.01, "{case}: flutter speed {vf} vs published {PUBLISHED_SPEED}");
        assert!(
            rel(*wf, PUBLISHED_OMEGA) < omega_tol,
            "{case}: flutter frequency {wf} vs published {PUBLISHED_OMEGA} (tolerance {omega_tol})"
        );
        fine.push((case, *vf, *wf));
    }
    // The k <= 6 table agrees with the k <= 2 one wherever the sweep looks.
    let (_, v2, w2) = fine[1];
    let (_, v6, w6) = fine[2];
    assert!(rel(v6, v2) < 1e-9 && rel(w6, w2) < 1e-9, "k <= 6: ({v6}, {w6}), k <= 2: ({v2}, {w2})");
}

#[test]
fn wide_sweep_finds_flutter_then_divergence() {
    for &(case, speed, omega, _) in CASES {
        let v = pk(case, "0.5:4:71");
        let fl = crossings(&v, "flutter");
        let dv = crossings(&v, "divergence");
        println!("{case}: 0.5:4:71 flutter {fl:?}, divergence {dv:?}");
        assert_eq!(fl.len(), 1, "{case}: one flutter crossing, got {fl:?}");
        assert!(rel(fl[0].0, speed) < 1e-3, "{case}: flutter speed {} vs determinant {speed}", fl[0].0);
        assert!(rel(fl[0].1, omega) < 1e-3, "{case}: flutter frequency {} vs determinant {omega}", fl[0].1);
        assert_eq!(dv.len(), 1, "{case}: one divergence crossing, got {dv:?}");
        assert!(rel(dv[0].0, DIVERGENCE_SPEED) < 1e-3, "{case}: divergence at {} vs {DIVERGENCE_SPEED}", dv[0].0);
        assert!(dv[0].0 > fl[0].0, "{case}: divergence before flutter");
    }
}

/// An elastic-only case (no rigid-body modes, g = 0) is analysed as what it is: by default the
/// `aeroelastic` scenario, with both elastic roots named; a rigid-only scenario asked for
/// explicitly has nothing to assemble and is refused with one line naming the case.
#[test]
fn analyze_of_an_elastic_only_case_defaults_to_the_aeroelastic_scenario() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = "tests/fixtures/cases/typical_section_jones";
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_aeroplant"))
            .args(["analyze", dir, "--json"])
            .args(extra)
            .current_dir(root)
            .output()
            .expect("run aeroplant")
    };
    let out = run(&[]);
    assert!(out.status.success(), "analyze {dir}: {}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).expect("analyze --json output");
    assert_eq!(v["scenario"], "aeroelastic");
    let names: Vec<&str> = v["eigenvalues"].as_array().unwrap().iter().filter_map(|r| r["mode"].as_str()).collect();
    for want in ["elastic:h", "elastic:theta"] {
        assert!(names.contains(&want), "{want} among the named roots {names:?}");
    }
    let out = run(&["--scenario", "flight-dynamics"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains("typical_section_jones") && err.contains("selects no modes"), "{err}");
}
