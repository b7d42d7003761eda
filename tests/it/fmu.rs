//! `aeroplant fmu` and the FMU it writes, checked from outside through FMPy
//! (`tools/python/fmu_check.py` in the repo's venv): fmpy's validation, a surface doublet through
//! `fmpy.simulate_fmu` against `aeroplant simulate` of the same commands (rigid and 6 elastic
//! modes), two instances in one process, instantiate → terminate → instantiate, fmi2Reset, a
//! refused communication step, and the one-line errors of the CLI.
//!
//! The FMU binary is the `aeroplant-fmu` cdylib. `cargo test --workspace` builds that package's
//! rlib only (its tests and bench link the rlib), never the `.so`, so [`fmu_library`] runs
//! `cargo build -p aeroplant-fmu --lib` itself, once, into the target directory of the aeroplant
//! binary under test (a no-op when it is fresh); `aeroplant fmu` then finds the `.so` next to
//! itself, as it does for users.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use crate::harness::{python, root};
use serde_json::Value;

/// Max |FMU − simulate| accepted on every output.
const TOLERANCE: f64 = 1e-12;

fn bin() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_aeroplant"))
}

/// Builds the cdylib next to the aeroplant binary (same profile, same target directory).
fn fmu_library() -> &'static Path {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let profile_dir = bin().parent().expect("target/<profile>");
        let target_dir = profile_dir.parent().expect("target");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(root()).args(["build", "-p", "aeroplant-fmu", "--lib", "--target-dir"]).arg(target_dir);
        if profile_dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        let out = cmd.output().expect("run cargo");
        assert!(out.status.success(), "cargo build -p aeroplant-fmu failed:\n{}", String::from_utf8_lossy(&out.stderr));
        let lib = profile_dir.join("libaeroplant_fmu.so");
        assert!(lib.is_file(), "{} not built", lib.display());
        lib
    })
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aeroplant-it-fmu-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_ok(args: &[&str]) -> String {
    let out = Command::new(bin()).args(args).output().unwrap();
    assert!(out.status.success(), "aeroplant {args:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn check(args: &[&str]) -> Value {
    let out = Command::new(python()).arg(root().join("tools/python/fmu_check.py")).args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "fmu_check.py {args:?} failed\nstdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| panic!("fmu_check.py: not JSON ({e}): {stdout}"))
}

/// Assembles the bundled male-uav case and exports it; returns (artifact, fmu).
fn export(dir: &Path, name: &str, assemble: &[&str]) -> (PathBuf, PathBuf) {
    export_with(dir, name, assemble, &[])
}

/// [`export`] with extra `aeroplant fmu` options (`--config`, `--rate`).
fn export_with(dir: &Path, name: &str, assemble: &[&str], fmu_args: &[&str]) -> (PathBuf, PathBuf) {
    fmu_library();
    let model = dir.join(format!("{name}.json"));
    let fmu = dir.join(format!("{name}.fmu"));
    let case = root().join("config/cases/male-uav");
    let mut args = vec!["assemble", case.to_str().unwrap()];
    args.extend(assemble);
    args.extend(["-o", model.to_str().unwrap()]);
    run_ok(&args);
    let mut args = vec!["fmu", model.to_str().unwrap(), "-o", fmu.to_str().unwrap()];
    args.extend(fmu_args);
    let msg = run_ok(&args);
    assert!(msg.starts_with(&format!("wrote {}", fmu.display())), "{msg}");
    let size = std::fs::metadata(&fmu).unwrap().len();
    eprintln!("{name}: {msg}{name}: FMU size {size} bytes");
    (model, fmu)
}

/// validate_fmu has no problems; a doublet on both ruddervators through fmpy.simulate_fmu equals
/// `aeroplant simulate` of the same doublet on every output and every step.
fn validate_and_compare(name: &str, assemble: &[&str]) {
    validate_and_compare_with(name, assemble, None, 3000);
}

/// As [`validate_and_compare`], with a plant config given to both `aeroplant fmu` and
/// `aeroplant simulate`; `rows` = duration 3 s at its rate.
fn validate_and_compare_with(name: &str, assemble: &[&str], config: Option<&str>, rows: u64) {
    let dir = tmp(name);
    let cfg = dir.join("plant.toml");
    let mut extra: Vec<&str> = Vec::new();
    if let Some(text) = config {
        std::fs::write(&cfg, text).unwrap();
        extra.extend(["--config", cfg.to_str().unwrap()]);
    }
    let (model, fmu) = export_with(&dir, name, assemble, &extra);
    let v = check(&["validate", fmu.to_str().unwrap()]);
    eprintln!("{name}: fmpy validate_fmu: {}", v["problems"]);
    assert_eq!(v["problems"], Value::Array(vec![]), "fmpy validation problems");

    let csv = dir.join(format!("{name}.csv"));
    let mut args = vec![
        "simulate",
        model.to_str().unwrap(),
        "--doublet",
        "ruddervator_L,0.05,0.5,0.5",
        "--doublet",
        "ruddervator_R,0.05,0.5,0.5",
        "--duration",
        "3",
        "-o",
        csv.to_str().unwrap(),
    ];
    args.extend(&extra);
    run_ok(&args);
    let d = check(&["doublet", fmu.to_str().unwrap(), csv.to_str().unwrap()]);
    eprintln!(
        "{name}: simulate_fmu vs simulate: max |diff| {} (worst {}; set directly: {}), {} rows x {} outputs, max \
         excursion {}",
        d["max_abs_diff"],
        d["worst_signal"],
        d["direct_max_abs_diff"],
        d["rows"],
        d["outputs"],
        d["max_output_excursion"]
    );
    assert!(d.get("error").is_none(), "{d}");
    assert_eq!(d["rows"], rows);
    assert!(d["max_abs_diff"].as_f64().unwrap() <= TOLERANCE, "FMU differs from simulate: {d}");
    // Set directly, the recorded commands give the recorded outputs bit for bit.
    assert_eq!(d["direct_max_abs_diff"].as_f64(), Some(0.0), "{d}");
    assert!(d["max_time_diff"].as_f64().unwrap() < 1e-9);
    // The doublet moved the plant: the comparison is not of two flat lines.
    assert!(d["max_output_excursion"].as_f64().unwrap() > 1e-3, "{d}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rigid_fmu_validates_and_equals_simulate() {
    validate_and_compare("rigid", &["--scenario", "flight-dynamics"]);
}

#[test]
fn elastic_fmu_validates_and_equals_simulate() {
    validate_and_compare("elastic6", &["--scenario", "aeroelastic", "--elastic", "6"]);
}

/// Non-default settings reach the FMU as they reach simulate: 500 Hz, explicit third-order
/// actuators, second-order ruddervators (one of them with its own bandwidth), other limits, a
/// nonzero trim. (FMPy interpolates its input table linearly, w0·v + w1·v, which can move a held
/// nonzero command by an ulp: the difference is then of that order, not 0.)
#[test]
fn configured_fmu_equals_simulate_with_the_same_config() {
    let cfg = "rate_hz = 500.0\n\
               [actuators.default]\norder = 3\na0 = 27000.0\na1 = 1900.0\na2 = 60.0\n\
               min_rad = -0.3\nmax_rad = 0.3\nrate_rad_s = 1.5\ntrim_rad = 0.01\n\
               [actuators.ruddervator_L]\norder = 2\nbandwidth_rad_s = 25.0\nzeta = 0.6\n\
               [actuators.ruddervator_R]\nbandwidth_rad_s = 30.0\n";
    validate_and_compare_with("configured", &["--scenario", "flight-dynamics"], Some(cfg), 1500);
}

#[test]
fn fmu_instances_restart_reset_and_refused_step() {
    let dir = tmp("instances");
    let (_model, fmu) = export(&dir, "rigid", &["--scenario", "flight-dynamics"]);
    let v = check(&["instances", fmu.to_str().unwrap()]);
    eprintln!("instances: {v}");
    let f = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    // Different inputs give different runs, and each run is the same alone or side by side.
    assert!(f("a_moved") > 1e-4 && f("b_moved") > 1e-4, "{v}");
    assert!(f("a_vs_b") > 1e-4, "{v}");
    assert_eq!(f("together_vs_alone_a"), 0.0);
    assert_eq!(f("together_vs_alone_b"), 0.0);
    assert_eq!(f("reinstantiated_vs_first"), 0.0);
    assert_eq!(f("after_reset_vs_first"), 0.0);
    // A non-multiple step: fmi2Error (3), one logged error naming the rule, state unchanged.
    assert_eq!(v["bad_step_status"], 3);
    let msgs = v["bad_step_messages"].as_array().unwrap();
    assert_eq!(msgs.len(), 1, "{v}");
    assert_eq!(msgs[0][0], 3);
    assert!(msgs[0][2].as_str().unwrap().contains("not a whole multiple of the plant step"), "{v}");
    assert_eq!(f("after_bad_step_vs_clean"), 0.0);
    assert_eq!(v["bad_input_status"], 3);
    assert!(v["bad_input_messages"][0][2].as_str().unwrap().contains("outside the position limits"), "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn one_line_error(args: &[&str], env: &[(&str, &str)]) -> String {
    let out = Command::new(bin()).args(args).envs(env.iter().copied()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "aeroplant {args:?}: {err}");
    // One error line, last; before it at most the plant's open-loop warning (the rigid model's
    // slow spiral runs, with a warning, as in simulate).
    let lines: Vec<&str> = err.trim_end().lines().collect();
    assert!(lines.last().is_some_and(|l| l.starts_with("error: ")), "{err}");
    assert!(lines[..lines.len() - 1].iter().all(|l| l.starts_with("aeroplant: warning: ")), "not one line: {err}");
    lines.last().unwrap().to_string()
}

#[test]
fn fmu_cli_errors_are_one_line() {
    let dir = tmp("errors");
    let out = dir.join("x.fmu");
    let o = out.to_str().unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"format\": \"aeroplant-model\", \"format_version\": 3, \"model\": 1}").unwrap();
    let e = one_line_error(&["fmu", bad.to_str().unwrap(), "-o", o], &[]);
    assert!(e.contains("bad.json"), "{e}");
    std::fs::write(&bad, "not json").unwrap();
    let e = one_line_error(&["fmu", bad.to_str().unwrap(), "-o", o], &[]);
    assert!(e.contains("not an aeroplant model artifact"), "{e}");
    let e = one_line_error(&["fmu", dir.join("missing.json").to_str().unwrap(), "-o", o], &[]);
    assert!(e.contains("missing.json") && e.contains("cannot read"), "{e}");
    assert!(!out.exists(), "no FMU is written on error");

    // A good model, but no FMU binary where it is looked for: says how to build it.
    let model = dir.join("rigid.json");
    let case = root().join("config/cases/male-uav");
    run_ok(&["assemble", case.to_str().unwrap(), "--scenario", "flight-dynamics", "-o", model.to_str().unwrap()]);
    let nowhere = dir.join("nowhere/libaeroplant_fmu.so");
    let e =
        one_line_error(&["fmu", model.to_str().unwrap(), "-o", o], &[("AEROPLANT_FMU_LIB", nowhere.to_str().unwrap())]);
    assert!(e.contains("cargo build --release -p aeroplant-fmu") && e.contains("AEROPLANT_FMU_LIB"), "{e}");
    let e = one_line_error(&["fmu", model.to_str().unwrap(), "--fmi", "3", "-o", o], &[]);
    assert!(e.contains("--fmi"), "{e}");
    let e = one_line_error(&["fmu", model.to_str().unwrap(), "--rate=-5", "-o", o], &[]);
    assert!(e.contains("--rate"), "{e}");
    assert!(!out.exists(), "no FMU is written on error");
    let _ = std::fs::remove_dir_all(&dir);
}
