//! `aeroplant analyze --json` on the bundled male-uav case: the documented keys are present and
//! consistent (every eigenvalue with its conjugate, 4×4 recovered matrices, the identity).

use std::process::Command;

use serde_json::Value;

fn analyze(args: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant")).arg("analyze").args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn json_has_documented_shape() {
    let v = analyze(&["--json"]);
    let eig = v["eigenvalues"].as_array().unwrap();
    assert_eq!(eig.len(), 12);
    for e in eig {
        assert!(e["re"].is_f64() && e["im"].is_f64() && e["mode"].is_string() && e["wn"].is_f64());
        let im = e["im"].as_f64().unwrap();
        if im != 0.0 {
            let re = e["re"].as_f64().unwrap();
            assert!(
                eig.iter().any(|o| o["re"].as_f64() == Some(re) && o["im"].as_f64() == Some(-im)),
                "conjugate of {e}"
            );
        }
    }
    let modes: Vec<&str> = eig.iter().map(|e| e["mode"].as_str().unwrap()).collect();
    for m in ["short-period", "phugoid", "roll", "spiral", "dutch-roll"] {
        assert!(modes.contains(&m), "{m} missing from {modes:?}");
    }
    assert_eq!(v["longitudinal"]["states"], serde_json::json!(["u", "w", "q", "theta"]));
    assert_eq!(v["lateral"]["states"], serde_json::json!(["beta", "p", "r", "phi"]));
    for plane in ["longitudinal", "lateral"] {
        let a = v[plane]["A"].as_array().unwrap();
        assert_eq!(a.len(), 4);
        assert!(a.iter().all(|r| r.as_array().unwrap().len() == 4));
        let b = v[plane]["B"].as_array().unwrap();
        // 4 surfaces and the engine's throttle × (δ, δ̇, δ̈)
        assert_eq!(b[0].as_array().unwrap().len(), 15);
        assert_eq!(v[plane]["inputs"].as_array().unwrap().len(), 15);
    }
    assert!(v["closed_form_max_rel_diff"].as_f64().unwrap() < 1e-10);
}

#[test]
fn text_table_lists_both_columns() {
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant")).arg("analyze").output().unwrap();
    let s = String::from_utf8(out.stdout).unwrap();
    assert!(s.contains("eigenvalue (assembled)") && s.contains("eigenvalue (closed form)"));
    assert!(s.contains("short-period") && s.contains("dutch-roll"));
    assert!(s.contains("max relative difference"));
}
