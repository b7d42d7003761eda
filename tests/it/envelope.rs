//! The model at another flight condition of the same case (`--at`, a model family): the case's
//! own condition gives the case's model bit for bit in every scenario, also after the family
//! went through the artifact's JSON; another condition gives the classical closed form at that
//! condition's trim; bad conditions are one line naming the field.

use std::process::Command;

use aeroplant::envelope::{Air, PointSpec};
use aeroplant::spec::{self, ModelOptions};
use aeroplant::statespace::ContinuousModel;

use crate::harness::root;

fn male_uav() -> spec::Loaded {
    spec::load(&root().join("config/cases/male-uav")).unwrap()
}

fn assert_same(a: &ContinuousModel, b: &ContinuousModel, what: &str) {
    assert_eq!(a.a, b.a, "{what}: A");
    assert_eq!(a.b, b.b, "{what}: B");
    assert_eq!(a.c, b.c, "{what}: C");
    assert_eq!(a.d, b.d, "{what}: D");
    assert_eq!(a.trim, b.trim, "{what}: trim");
    assert_eq!(a.outputs, b.outputs, "{what}: outputs");
}

#[test]
fn the_case_condition_reproduces_the_case_model_in_every_scenario() {
    let l = male_uav();
    for scenario in ["flight-dynamics", "full-frequency", "quasi-steady-aeroelastic", "aeroelastic"] {
        let opts = ModelOptions { scenario: Some(scenario.into()), elastic: Some("2".into()), ..Default::default() };
        let built = spec::build(&l, &opts.validate().unwrap()).unwrap();
        let case_point = PointSpec { v_m_s: l.case.flight.v, air: Air::Case }.resolve(&l.case.flight).unwrap();
        let at = built.family.at(&case_point).unwrap();
        assert_same(&at.assembled.model, &built.result.assembled.model, scenario);
        // Through the artifact: the family's JSON reads back to the same models.
        let json = serde_json::to_string(&built.family).unwrap();
        let back: aeroplant::envelope::ModelFamily = serde_json::from_str(&json).unwrap();
        assert_eq!(back, built.family, "{scenario}: family through JSON");
        let other = PointSpec { v_m_s: 57.0, air: Air::AltitudeM(1500.0) }.resolve(&l.case.flight).unwrap();
        assert_same(
            &back.at(&other).unwrap().assembled.model,
            &built.family.at(&other).unwrap().assembled.model,
            scenario,
        );
        // `--at` through the spec is the family's model there.
        let opts_at = ModelOptions { at: Some("V=57,altitude=1500".into()), ..opts.clone() };
        let built_at = spec::build(&l, &opts_at.validate().unwrap()).unwrap();
        assert_same(&built_at.result.assembled.model, &built.family.at(&other).unwrap().assembled.model, scenario);
        assert_eq!(built_at.result.assembled.model.trim.v_m_s, 57.0);
    }
}

fn analyze(args: &[&str]) -> (bool, serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant")).arg("analyze").args(args).output().unwrap();
    let v = serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
    (out.status.success(), v, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Flight dynamics at other conditions: the assembled model recovers the classical
/// longitudinal and lateral equations evaluated at that condition's trim (an independent
/// closed form), and the trim balances lift with the case's weight.
#[test]
fn another_condition_matches_the_closed_form_at_its_trim() {
    let dir = root().join("config/cases/male-uav");
    let l = male_uav();
    let case_lift = l.case.derivatives.as_ref().unwrap().cl0 * l.case.flight.q();
    for at in ["V=42", "V=60,altitude=2000", "V=75,rho=0.9"] {
        let (ok, v, err) = analyze(&[dir.to_str().unwrap(), "--json", "--at", at]);
        assert!(ok, "{at}: {err}");
        let diff = v["closed_form_max_rel_diff"].as_f64().unwrap();
        assert!(diff < 1e-12, "{at}: closed form differs by {diff}");
        let f = &v["flight_condition"];
        let q = f["q_pa"].as_f64().unwrap();
        let cl0 = f["trim"]["cl0"].as_f64().unwrap();
        assert!((cl0 * q - case_lift).abs() <= 1e-12 * case_lift, "{at}: lift {cl0} at q {q}");
        let d = f["trim"]["delta_rad"].as_array().unwrap();
        // ruddervators alike, ailerons not deflected
        assert_eq!(d[0].as_f64(), Some(0.0));
        assert_eq!(d[2], d[3]);
    }
}

#[test]
fn bad_conditions_are_one_line_naming_the_field() {
    let dir = root().join("config/cases/male-uav");
    for (at, expect) in [
        ("V=-5", "V: -5 is not finite and > 0"),
        ("V=NaN", "V: NaN is not finite and > 0"),
        ("V=50,rho=0", "rho: 0 is not finite and > 0"),
        ("V=50,altitude=30000", "altitude: 30000 m is outside the ISA's range 0 to 20000 m"),
        ("rho=1", "gives no V"),
    ] {
        let (ok, _, err) = analyze(&[dir.to_str().unwrap(), "--at", at]);
        assert!(!ok, "{at} accepted");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{at}: {err}");
        assert!(lines[0].contains("--at") && lines[0].contains(expect), "{at}: {err}");
    }
}

fn flutter_speed(args: &[&str]) -> Result<f64, String> {
    let dir = root().join("config/cases/bah_plane");
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant"))
        .arg("flutter")
        .arg(&dir)
        .args(["--speeds", "300:500:41", "--json"])
        .args(args)
        .output()
        .unwrap();
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let c = v["crossings"].as_array().expect("crossings");
    let first = c
        .iter()
        .find(|c| c["kind"] == "flutter" && c["mode"].as_str().is_some_and(|m| m.starts_with("elastic")))
        .expect("an elastic flutter crossing");
    Ok(first["speed"].as_f64().unwrap())
}

/// A case with two Mach tables (bah_plane: Mach 0 and 0.2): between them the state-space model
/// on the interpolated coefficients flutters where p-k on the interpolated table does (within
/// the fit gate's 0.5 %), and a Mach outside the tables is refused.
#[test]
fn between_two_mach_tables_the_state_space_flutter_matches_pk_on_the_interpolated_table() {
    for at in ["V=100,rho=1.225", "V=50,rho=1.225"] {
        let ss = flutter_speed(&["--at", at]).unwrap();
        let pk = flutter_speed(&["--at", at, "--method", "pk"]).unwrap();
        let rel = (ss - pk).abs() / pk;
        eprintln!("{at}: state-space {ss:.3} m/s, p-k {pk:.3} m/s, {:.3} %", 100.0 * rel);
        assert!(rel < 0.005, "{at}: state-space {ss} vs p-k {pk}");
    }
    let e = flutter_speed(&["--at", "V=250,rho=1.225"]).unwrap_err();
    assert!(e.contains("Mach 0.25 is outside the tabulated Mach range 0 to 0.2"), "{e}");
    let l = spec::load(&root().join("config/cases/bah_plane")).unwrap();
    let opts = ModelOptions { scenario: Some("aeroelastic".into()), ..Default::default() };
    let b = spec::build(&l, &opts.validate().unwrap()).unwrap();
    // At a table's own Mach the family's aerodynamics are that table's fit, bit for bit.
    let (at_02, _, _) = b.family.aero_at(0.2).unwrap();
    assert_eq!(&at_02, &b.prepared.as_ref().unwrap().aero_fit);
    let (lo, _, _) = b.family.aero_at(0.0).unwrap();
    let (mid, tables, _) = b.family.aero_at(0.1).unwrap();
    assert!(tables.contains("weight 0.5"), "{tables}");
    let eps = 8.0 * f64::EPSILON;
    for (x, (y, z)) in mid.a0.iter().zip(lo.a0.iter().zip(at_02.a0.iter())) {
        assert!((x - 0.5 * (y + z)).abs() <= eps * y.abs().max(z.abs()).max(1e-300));
    }
    assert!(b.family.aero_at(0.25).is_err());
}
