//! `aeroplant assemble` → `aeroplant export --format npz` → numpy (an independent reader)
//! reproduces the eigenvalues of A and the names. numpy comes from the repo's Python venv,
//! made on first use ([`crate::python_venv`]).

use std::path::Path;

use crate::harness::python;
use std::process::Command;

use aeroplant::artifact::ModelArtifact;
use nalgebra::Complex;

#[test]
fn numpy_reads_npz_and_reproduces_eigenvalues() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let model = dir.join("export_npz_model.json");
    let npz = dir.join("export_npz_model.npz");
    let bin = env!("CARGO_BIN_EXE_aeroplant");
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/male-uav");
    let st = Command::new(bin)
        .arg("assemble")
        .arg(&case)
        .args(["--scenario", "aeroelastic", "--elastic", "2", "-o"])
        .arg(&model)
        .status()
        .unwrap();
    assert!(st.success());
    assert!(Command::new(bin).arg("export").arg(&model).arg("-o").arg(&npz).status().unwrap().success());
    let out = Command::new(python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/python/npz_eigs.py"))
        .arg(&npz)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();

    let a = ModelArtifact::read(&model).unwrap();
    assert_eq!(v["shapes"]["A"], serde_json::json!([a.model.n_states(), a.model.n_states()]));
    let names: Vec<String> = a.model.states.iter().map(|s| s.name.clone()).collect();
    assert_eq!(v["state_names"], serde_json::json!(names));
    assert_eq!(v["surfaces"], serde_json::json!(a.model.surfaces));
    assert_eq!(v["V"].as_f64(), Some(a.model.trim.v_m_s));

    let ours = aeroplant::analysis::eigen::eigenvalues(&a.model.a, "A").unwrap();
    let theirs: Vec<Complex<f64>> = v["eigenvalues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| Complex::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect();
    assert_eq!(ours.len(), theirs.len());
    // Each of our eigenvalues has a numpy eigenvalue within 1e-9 relative to the spectral scale
    // (LAPACK dgeev vs balanced faer, both backward stable; near-zero rigid roots dominate).
    let scale = ours.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let mut worst = 0.0f64;
    for z in &ours {
        let d = theirs.iter().map(|t| (t - z).norm()).fold(f64::INFINITY, f64::min);
        worst = worst.max(d / scale);
    }
    eprintln!("npz/numpy eigenvalue agreement: max |Δλ|/max|λ| = {worst:.3e}");
    assert!(worst < 1e-9, "{worst:e}");
}

#[test]
fn artifact_of_another_version_is_rejected() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let p = dir.join("artifact_v99.json");
    std::fs::write(&p, r#"{"format":"aeroplant-model","format_version":99}"#).unwrap();
    let e = ModelArtifact::read(&p).unwrap_err().to_string();
    assert!(e.contains("artifact_v99.json") && e.contains("format_version 99"), "{e}");
    std::fs::write(&p, r#"{"format":"something-else","format_version":1}"#).unwrap();
    let e = ModelArtifact::read(&p).unwrap_err().to_string();
    assert!(e.contains("format 'something-else'"), "{e}");
}

/// A format v2 artifact (modal outputs `xi:<mode>`, unit `-`) reads with the v3 names: the
/// outputs as the plant publishes them (`eta_<j>`, `eta_dot_<j>`, labelled), units `1`.
#[test]
fn older_artifact_outputs_are_renamed_to_the_wire_names() {
    use aeroplant::plant::synthetic::synthetic_aircraft;
    let syn = synthetic_aircraft(2, 1, &["elevator"], 3);
    let prov = aeroplant::artifact::Provenance {
        case: "synthetic".into(),
        case_dir: ".".into(),
        case_hash: "0".into(),
        scenario: "aeroelastic".into(),
        modes: vec!["E01".into(), "E02".into()],
        n_lag_states: 1,
        fit_method: None,
        lag_roots: vec![],
        fit_max_error: None,
        fit_choices: None,
        gate: None,
        gust_fit: None,
        generator: "test".into(),
    };
    let art = ModelArtifact::new(prov, syn.model.clone());
    let mut v = serde_json::to_value(&art).unwrap();
    v["format_version"] = serde_json::json!(2);
    for o in v["model"]["outputs"].as_array_mut().unwrap() {
        if let Some(label) = o.get("label").and_then(|l| l.as_str()).map(str::to_string) {
            let rate = o["name"].as_str().unwrap().starts_with("eta_dot_");
            o["name"] = serde_json::json!(format!("{}:{label}", if rate { "xidot" } else { "xi" }));
            o["unit"] = serde_json::json!(if rate { "-/s" } else { "-" });
            o.as_object_mut().unwrap().remove("label");
        }
    }
    let p = Path::new(env!("CARGO_TARGET_TMPDIR")).join("artifact_v2_names.json");
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let back = ModelArtifact::read(&p).unwrap();
    let names: Vec<(&str, &str, Option<&str>)> =
        back.model.outputs.iter().map(|o| (o.name.as_str(), o.unit.as_str(), o.label.as_deref())).collect();
    let want: Vec<(&str, &str, Option<&str>)> =
        syn.model.outputs.iter().map(|o| (o.name.as_str(), o.unit.as_str(), o.label.as_deref())).collect();
    assert_eq!(names, want);
    assert!(names.contains(&("eta_dot_2", "1/s", Some("E02"))), "{names:?}");
}
