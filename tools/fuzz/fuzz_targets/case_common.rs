//! Shared by the two case targets: the checks on a case that validated.

use aeroplant::io::case::CaseError;
use aeroplant::model::Case;

/// What `load_case` / `parse_case` promise about a validated case.
pub fn check_case(case: &Case) {
    let f = &case.flight;
    for (k, v) in [("V", f.v), ("rho", f.rho), ("g", f.g)] {
        assert!(v.is_finite() && v > 0.0, "{k} = {v}");
    }
    assert!(f.mach.is_finite() && f.mach >= 0.0, "mach = {}", f.mach);
    for (k, v) in [("alpha0", f.alpha0_rad), ("theta0", f.theta0_rad)] {
        assert!(v.is_finite() && v.abs() <= std::f64::consts::FRAC_PI_2, "{k} = {v} rad");
    }
    let r = &case.reference;
    assert!(r.c_ref > 0.0 && r.b_semichord > 0.0, "c_ref {} b {}", r.c_ref, r.b_semichord);
    assert!(!case.modes.is_empty(), "a case without modes");
    for m in &case.modes {
        assert!(m.generalized_mass.is_finite() && m.generalized_mass > 0.0, "mode {}", m.name);
        assert!(m.freq_hz.is_finite() && m.freq_hz >= 0.0, "mode {}", m.name);
    }
    for (i, s) in case.surfaces.iter().enumerate() {
        assert!(!s.trim().is_empty(), "empty surface name");
        assert!(!case.surfaces[..i].contains(s), "duplicate surface {s}");
    }
    if case.derivatives_only {
        assert!(case.structure.is_none() && case.aero.is_none());
        assert!(case.mass.is_some() && case.derivatives.is_some(), "derivatives-only without mass/derivatives");
        assert!(case.has_unit_rigid_modes(), "derivatives-only case without the six unit rigid modes");
    }
    if let Some(d) = &case.derivatives {
        let names: Vec<&String> = d.controls.iter().map(|c| &c.surface).collect();
        assert!(names.iter().copied().eq(case.surfaces.iter()), "control derivatives {names:?} vs {:?}", case.surfaces);
        assert!(r.s.is_some() && r.b_span.is_some() && case.mass.is_some());
    }
    if let Some(a) = &case.aero {
        for s in &a.sets {
            assert_eq!(s.k.len(), s.qhh_names.len(), "{}", s.label);
            assert!(s.k.windows(2).all(|w| w[0] < w[1]), "{}: k not increasing", s.label);
        }
    }
    assert!(case.content_hash.len() == 64 && case.content_hash.bytes().all(|b| b.is_ascii_hexdigit()));
}

/// Every error renders (Display of a file path, a key and a message).
pub fn check_error(e: &CaseError) {
    let msg = e.to_string();
    assert!(msg.starts_with("/fuzz/case/"), "error does not name the file: {msg}");
}

/// `FUZZ_SHOW=1` in the environment: print each input's outcome to stderr (for checking what
/// the seeds reach: `FUZZ_SHOW=1 cargo fuzz run ... <target> corpus/<target> -- -runs=0`).
pub fn show() -> bool {
    static SHOW: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *SHOW.get_or_init(|| std::env::var_os("FUZZ_SHOW").is_some())
}
