//! The Python venv of the cross-language tests (numpy for the `.npz` export, the zenoh and
//! iceoryx2 Python controllers, fmpy, the MCAP and Foxglove clients), made on demand.
//!
//! `cargo test --workspace` on a fresh clone must pass with nothing run before it, so the first
//! test that needs Python runs `tools/python/setup.sh` (the same script a user runs by hand, with
//! the same `requirements.txt`). The script holds an exclusive lock on `tools/python/.venv.lock`
//! for its whole check-and-install, so test threads of one binary and several test binaries that
//! ask at the same time make the venv once; the others wait and then find it current. Within one
//! process the result is cached, so the script runs once per test binary (a no-op when current).
//! When the venv cannot be made (no registry, no `venv` module), every test that needs it fails
//! with one line saying what to run; none is skipped.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use crate::harness::root;

/// `$AEROPLANT_PYTHON`, or the repo's venv interpreter after `setup.sh` made it current.
pub fn interpreter() -> PathBuf {
    if let Ok(p) = std::env::var("AEROPLANT_PYTHON") {
        return PathBuf::from(p);
    }
    static VENV: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let made = VENV.get_or_init(|| {
        let root = root();
        ensure(&root.join("tools/python/setup.sh"), &root.join("tools/python/.venv"), None)
    });
    match made {
        Ok(py) => py.clone(),
        Err(line) => panic!("{line}"),
    }
}

/// Run `setup` for the venv `venv` (`AEROPLANT_VENV`), optionally with another `PYTHON`; the
/// venv's interpreter, or the one line a test fails with.
pub fn ensure(setup: &Path, venv: &Path, python: Option<&str>) -> Result<PathBuf, String> {
    let mut cmd = Command::new("bash");
    cmd.arg(setup).env("AEROPLANT_VENV", venv).stdin(Stdio::null()).stdout(Stdio::inherit()).stderr(Stdio::inherit());
    if let Some(p) = python {
        cmd.env("PYTHON", p);
    }
    let status = cmd.status().map_err(|e| format!("cannot run bash {}: {e}", setup.display()))?;
    let py = venv.join("bin/python");
    if status.success() && py.is_file() {
        Ok(py)
    } else {
        Err(format!(
            "the Python venv {} could not be made ({} exited with {status}); run `bash tools/python/setup.sh` \
             where PyPI is reachable, or set AEROPLANT_PYTHON to a Python with tools/python/requirements.txt",
            venv.display(),
            setup.display()
        ))
    }
}

/// A scratch copy of `setup.sh` next to a requirements file without packages, so the race test
/// makes a real venv without the registry.
fn scratch(name: &str) -> (PathBuf, PathBuf) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("venv-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(root().join("tools/python/setup.sh"), dir.join("setup.sh")).unwrap();
    std::fs::write(dir.join("requirements.txt"), "# no packages: the test makes an empty venv\n").unwrap();
    (dir.join("setup.sh"), dir.join(".venv"))
}

fn creations(venv: &Path) -> usize {
    let log = venv.with_extension("log");
    std::fs::read_to_string(log).unwrap_or_default().lines().filter(|l| l.starts_with("created ")).count()
}

#[test]
fn racing_callers_make_the_venv_once() {
    let (setup, venv) = scratch("race");
    // Four threads of this binary, and two other processes, all at once.
    let others: Vec<_> = (0..2)
        .map(|_| {
            Command::new("bash")
                .arg(&setup)
                .env("AEROPLANT_VENV", &venv)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let threads: Vec<_> = (0..4)
        .map(|_| {
            let (s, v) = (setup.clone(), venv.clone());
            std::thread::spawn(move || ensure(&s, &v, None))
        })
        .collect();
    for t in threads {
        let py = t.join().unwrap().expect("venv made");
        assert!(py.is_file());
    }
    for mut p in others {
        assert!(p.wait().unwrap().success());
    }
    assert_eq!(creations(&venv), 1, "six concurrent callers must make the venv exactly once");
    let stamp = std::fs::read_to_string(venv.join(".requirements.sha")).unwrap();
    assert_eq!(stamp.trim().len(), 64, "the stamp is the requirements' SHA-256");

    // A changed requirements file makes the venv stale: it is updated in place, not re-made.
    let req = setup.with_file_name("requirements.txt");
    std::fs::write(&req, "# no packages, changed\n").unwrap();
    ensure(&setup, &venv, None).unwrap();
    assert_eq!(creations(&venv), 1);
    assert_ne!(std::fs::read_to_string(venv.join(".requirements.sha")).unwrap(), stamp);
    let _ = std::fs::remove_dir_all(setup.parent().unwrap());
}

#[test]
fn a_venv_that_cannot_be_made_fails_with_what_to_run() {
    let (setup, venv) = scratch("fail");
    let err = ensure(&setup, &venv, Some("/nonexistent/python3")).unwrap_err();
    assert!(!err.contains('\n'), "one line: {err}");
    assert!(err.contains("bash tools/python/setup.sh") && err.contains("AEROPLANT_PYTHON"), "{err}");
    assert!(!venv.join(".requirements.sha").exists());
    let _ = std::fs::remove_dir_all(setup.parent().unwrap());
}
