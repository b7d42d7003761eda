//! Case directories: `manifest.toml` (+ `derivatives.toml`) → validated [`Case`], and the
//! complete case ([`load`]: the case with the matrices its files hold, [`super::matrices`]).
//!
//! Two stages, as in ripgrep's argument handling: the TOML is first parsed into raw structs
//! with `deny_unknown_fields` (descriptive strings such as `description`, `trim`, `units`,
//! `generator`, `note` and the `*_note`/`*_convention` fields are accepted and ignored, and
//! `[meta]` of the derivatives file is free-form), then validated into typed values. Every
//! error names the file, the section and the key, on one line.
//!
//! A **derivatives-only case** has no `[[modes]]`, `[structure]` or `[aero]`: its six unit
//! rigid-body modes (Tx, Ty, Tz, Rx, Ry, Rz) and their generalized masses come from `[mass]`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::matrices::{load_matrices, MatrixError};
use crate::conventions::AeroSign;
use crate::model::{
    Case, CaseMatrices, ControlDerivatives, Derivatives, FlightCondition, MassProps, Mode, ModeKind, Reference, Thrust,
    RIGID_MODE_NAMES, THROTTLE_CHANNEL,
};

/// A case-loading error. `Display` is one line naming the file and the offending key.
#[derive(Debug, Error)]
pub enum CaseError {
    #[error("{file}: cannot read: {err}")]
    Io { file: PathBuf, err: std::io::Error },
    #[error("{file}: {location}: {message}")]
    Toml {
        file: PathBuf,
        /// `[section] line N` (or `line N` at top level).
        location: String,
        message: String,
    },
    #[error("{file}: {key}: {message}")]
    Invalid {
        file: PathBuf,
        /// `[section] key`, e.g. `[mass] Ixx`.
        key: String,
        message: String,
    },
    /// A matrix the case names (OP4 file, shape, values).
    #[error(transparent)]
    Matrices(#[from] MatrixError),
}

impl CaseError {
    pub(crate) fn invalid(file: &Path, key: impl Into<String>, message: impl Into<String>) -> Self {
        CaseError::Invalid { file: file.to_path_buf(), key: key.into(), message: message.into() }
    }
}

// ---------------------------------------------------------------------------------------------
// Raw forms
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManifest {
    model: RawModel,
    flight_condition: RawFlight,
    reference: RawReference,
    mass: Option<RawMass>,
    aero: Option<toml::Table>,
    structure: Option<RawStructure>,
    modes: Option<Vec<RawMode>>,
    controls: Option<Vec<RawControl>>,
    sensors: Option<Vec<RawSensor>>,
    thrust: Option<RawThrust>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawThrust {
    max_n: Option<f64>,
    point_body_m: Option<Vec<f64>>,
    direction_body: Option<Vec<f64>>,
    lag_s: Option<f64>,
    shape: Option<String>,
    #[allow(dead_code)]
    description: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    name: String,
    file: String,
    matrix: String,
    position_body: Option<Vec<f64>>,
    #[allow(dead_code)]
    description: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    name: String,
    #[allow(dead_code)]
    description: Option<String>,
    #[allow(dead_code)]
    units: Option<String>,
    #[allow(dead_code)]
    generator: Option<String>,
    #[allow(dead_code)]
    note: Option<String>,
}

#[allow(non_snake_case)]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFlight {
    V: Option<f64>,
    rho: Option<f64>,
    mach: Option<f64>,
    g: Option<f64>,
    alpha0_deg: Option<f64>,
    theta0_deg: Option<f64>,
    gamma0_deg: Option<f64>,
    q_inf: Option<f64>,
    altitude_m: Option<f64>,
    #[allow(dead_code)]
    trim: Option<String>,
    #[allow(dead_code)]
    note: Option<String>,
}

#[allow(non_snake_case)]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawReference {
    S: Option<f64>,
    c_ref: Option<f64>,
    b_ref_semichord: Option<f64>,
    b_span: Option<f64>,
    aspect_ratio: Option<f64>,
    x_le_mac_from_nose: Option<f64>,
    #[allow(dead_code)]
    moment_reference: Option<String>,
    #[allow(dead_code)]
    note: Option<String>,
}

#[allow(non_snake_case)]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMass {
    m: Option<f64>,
    Ixx: Option<f64>,
    Iyy: Option<f64>,
    Izz: Option<f64>,
    Ixz: Option<f64>,
    Ixy: Option<f64>,
    Iyz: Option<f64>,
    cg_from_nose_x_aft: Option<f64>,
    cg_z_above_FRL: Option<f64>,
    cg_percent_mac: Option<f64>,
    #[allow(dead_code)]
    inertia_convention: Option<String>,
    #[allow(dead_code)]
    note: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStructure {
    file: Option<String>,
    matrices: Option<Vec<String>>,
    n_modes: Option<usize>,
    n_rigid: Option<usize>,
    n_elastic: Option<usize>,
    structural_damping_zeta: Option<f64>,
    #[allow(dead_code)]
    elastic_mode_normalisation: Option<String>,
    #[allow(dead_code)]
    note: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMode {
    index: Option<usize>,
    name: String,
    kind: String,
    #[allow(dead_code)]
    symmetry: Option<String>,
    freq_hz: Option<f64>,
    #[allow(dead_code)]
    description: Option<String>,
    generalized_mass: Option<f64>,
    generalized_stiffness: Option<f64>,
    damping_zeta: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawControl {
    index: Option<usize>,
    name: String,
    #[allow(dead_code)]
    description: Option<String>,
    #[allow(dead_code)]
    positive: Option<String>,
    #[allow(dead_code)]
    unit: Option<String>,
    hinge_axis_body: Option<Vec<f64>>,
    hinge_point_body: Option<Vec<f64>>,
    #[allow(dead_code)]
    n_panels: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAeroMach {
    mach: f64,
    k: Option<Vec<f64>>,
    qhh_names: Vec<String>,
    qhc_names: Option<Vec<String>>,
    qhg_names: Option<Vec<String>>,
    #[allow(dead_code)]
    note: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGust {
    file: String,
    columns: Vec<String>,
    qhg_names: Vec<String>,
    #[allow(dead_code)]
    note: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDerivativesFile {
    #[allow(dead_code)]
    meta: Option<toml::Table>,
    longitudinal: RawLongitudinal,
    lateral: RawLateral,
    control: Option<BTreeMap<String, RawControlDerivs>>,
}

#[allow(non_snake_case)]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLongitudinal {
    CL0: Option<f64>,
    CD0: Option<f64>,
    Cm0: Option<f64>,
    CL_alpha: Option<f64>,
    CD_alpha: Option<f64>,
    Cm_alpha: Option<f64>,
    CL_q: Option<f64>,
    Cm_q: Option<f64>,
    CD_q: Option<f64>,
    CL_alphadot: Option<f64>,
    Cm_alphadot: Option<f64>,
    CL_u: Option<f64>,
    CD_u: Option<f64>,
    Cm_u: Option<f64>,
}

#[allow(non_snake_case)]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLateral {
    CY_beta: Option<f64>,
    Cl_beta: Option<f64>,
    Cn_beta: Option<f64>,
    CY_p: Option<f64>,
    Cl_p: Option<f64>,
    Cn_p: Option<f64>,
    CY_r: Option<f64>,
    Cl_r: Option<f64>,
    Cn_r: Option<f64>,
    CY_betadot: Option<f64>,
    Cl_betadot: Option<f64>,
    Cn_betadot: Option<f64>,
}

#[allow(non_snake_case)]
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawControlDerivs {
    CL_delta: Option<f64>,
    CD_delta: Option<f64>,
    Cm_delta: Option<f64>,
    CY_delta: Option<f64>,
    Cl_delta: Option<f64>,
    Cn_delta: Option<f64>,
    CL_deltadot: Option<f64>,
    CD_deltadot: Option<f64>,
    Cm_deltadot: Option<f64>,
    CY_deltadot: Option<f64>,
    Cl_deltadot: Option<f64>,
    Cn_deltadot: Option<f64>,
}

// The validated `[structure]`, `[aero]` and `[[sensors]]` specifications are part of the case
// ([`crate::model`]); re-exported here, where they are parsed.
pub use crate::model::{AeroMachSet, AeroSpec, GustSpec, SensorSpec, StructureSpec};

// ---------------------------------------------------------------------------------------------
// Loading
// ---------------------------------------------------------------------------------------------

fn read_text(path: &Path) -> Result<String, CaseError> {
    std::fs::read_to_string(path).map_err(|err| CaseError::Io { file: path.to_path_buf(), err })
}

/// Section header (`[a.b]` or `[[a]]`) in force at byte offset `pos` (the line holding `pos`
/// included), the 1-based line, and the key assigned on that line, if any.
pub(crate) fn locate(text: &str, pos: usize) -> (Option<String>, usize, Option<String>) {
    let pos = pos.min(text.len());
    let line_end = text[pos..].find('\n').map(|i| pos + i).unwrap_or(text.len());
    let upto = &text[..line_end];
    let line = text[..pos].matches('\n').count() + 1;
    let this_line = upto.rsplit('\n').next().unwrap_or("");
    let key = this_line
        .split_once('=')
        .map(|(k, _)| k.trim().trim_matches('"').to_string())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    let section = upto.lines().rev().find_map(|l| {
        let t = l.trim();
        if t.starts_with('[') {
            let name = t.trim_start_matches('[');
            let end = name.find(']')?;
            Some(name[..end].trim().to_string())
        } else {
            None
        }
    });
    (section, line, key)
}

fn toml_error(file: &Path, text: &str, e: toml::de::Error) -> CaseError {
    // An empty span at 0 or one over the whole document (a missing top-level table) has no
    // useful line.
    let span = e.span().filter(|s| !(s.start == 0 && (s.end == 0 || s.end >= text.trim_end().len())));
    let (section, line, key) = span.map(|s| locate(text, s.start)).unwrap_or((None, 0, None));
    let mut location = match section {
        Some(s) => format!("[{s}]"),
        None => "top level".to_string(),
    };
    if let Some(k) = key {
        location.push(' ');
        location.push_str(&k);
    }
    if line > 0 {
        location.push_str(&format!(" (line {line})"));
    }
    let message = e.message().replace('\n', " ");
    CaseError::Toml { file: file.to_path_buf(), location, message }
}

fn parse_toml<T: serde::de::DeserializeOwned>(file: &Path, text: &str) -> Result<T, CaseError> {
    toml::from_str(text).map_err(|e| toml_error(file, text, e))
}

/// Validation helpers bound to one file.
struct Check<'a> {
    file: &'a Path,
}

impl Check<'_> {
    fn err(&self, section: &str, key: &str, msg: impl Into<String>) -> CaseError {
        let key = if key.is_empty() { format!("[{section}]") } else { format!("[{section}] {key}") };
        CaseError::invalid(self.file, key, msg)
    }
    fn finite(&self, section: &str, key: &str, v: f64) -> Result<f64, CaseError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(section, key, format!("must be a finite number, got {v}")))
        }
    }
    fn required(&self, section: &str, key: &str, v: Option<f64>) -> Result<f64, CaseError> {
        match v {
            Some(v) => self.finite(section, key, v),
            None => Err(self.err(section, key, "missing required key")),
        }
    }
    fn optional(&self, section: &str, key: &str, v: Option<f64>) -> Result<Option<f64>, CaseError> {
        v.map(|v| self.finite(section, key, v)).transpose()
    }
    fn positive(&self, section: &str, key: &str, v: Option<f64>) -> Result<f64, CaseError> {
        let v = self.required(section, key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(section, key, format!("must be > 0, got {v}")))
        }
    }
    fn positive_opt(&self, section: &str, key: &str, v: Option<f64>) -> Result<Option<f64>, CaseError> {
        match v {
            None => Ok(None),
            Some(_) => self.positive(section, key, v).map(Some),
        }
    }
}

/// A complete case: the validated manifest and, when it has `[structure]` and `[aero]`, the
/// matrices they name.
pub struct Loaded {
    pub case: Case,
    pub matrices: Option<CaseMatrices>,
}

/// Load a case directory completely: [`load_case`], then, for a case with `[structure]` and
/// `[aero]`, its matrices ([`load_matrices`]).
pub fn load(dir: &Path) -> Result<Loaded, CaseError> {
    let case = load_case(dir)?;
    let matrices = if case.structure.is_some() && case.aero.is_some() { Some(load_matrices(&case)?) } else { None };
    Ok(Loaded { case, matrices })
}

/// Load and validate a case directory (`manifest.toml`, optional `derivatives.toml`): the
/// manifest stage of [`load`], for the uses that need no matrix (derivatives, flight condition,
/// modes). The
/// `[structure]` and `[aero]` files are read too (their bytes extend `content_hash`); one that
/// cannot be read is an error naming the manifest and the key (`[structure] file`).
pub fn load_case(dir: &Path) -> Result<Case, CaseError> {
    let manifest_path = dir.join("manifest.toml");
    let text = read_text(&manifest_path)?;
    let (mut case, mut hasher) =
        validate_case(dir, &text, |deriv_path| deriv_path.exists().then(|| read_text(deriv_path)))?;
    let mut extras: Vec<(&str, &PathBuf)> = case.structure.iter().map(|s| ("[structure] file", &s.file)).collect();
    extras.extend(case.aero.iter().map(|a| ("[aero] file", &a.file)));
    extras.extend(case.aero.iter().filter_map(|a| a.gust.as_ref()).map(|g| ("[aero.gust] file", &g.file)));
    let mut seen = std::collections::BTreeSet::new();
    for s in &case.sensors {
        if seen.insert(s.file.clone()) {
            extras.push(("[sensors] file", &s.file));
        }
    }
    for (key, extra) in extras {
        // A file the manifest names but that cannot be read: the manifest's key is the error.
        let bytes = std::fs::read(extra)
            .map_err(|e| CaseError::invalid(&manifest_path, key, format!("cannot read {}: {e}", extra.display())))?;
        hasher.update(extra.file_name().map(|n| n.as_encoded_bytes()).unwrap_or_default());
        hasher.update(b"\0");
        hasher.update(&bytes);
    }
    case.content_hash = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect::<String>();
    Ok(case)
}

/// Validate a case given as text, without touching the file system: `manifest` is the content
/// of `dir/manifest.toml`, `derivatives` that of `dir/derivatives.toml` (`None`: no such file).
/// `dir` only names the files in errors and resolves the `[structure]` / `[aero]` file paths,
/// which are neither read nor checked here. Same checks, order and errors as [`load_case`]
/// (but for the readability of those files);
/// `content_hash` covers the two texts only ([`load_case`] also hashes the OP4 files it reads,
/// so the hashes agree for derivatives-only cases).
pub fn parse_case(dir: &Path, manifest: &str, derivatives: Option<&str>) -> Result<Case, CaseError> {
    let (mut case, hasher) = validate_case(dir, manifest, |_| derivatives.map(|d| Ok(d.to_string())))?;
    case.content_hash = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect::<String>();
    Ok(case)
}

/// The body of [`load_case`] / [`parse_case`]: `text` is the manifest, `read_derivatives` gives
/// the derivatives file's text (`None` if there is none), asked for only once the manifest is
/// valid. Returns the case with an empty `content_hash` and the hasher fed so far.
fn validate_case(
    dir: &Path,
    text: &str,
    read_derivatives: impl FnOnce(&Path) -> Option<Result<String, CaseError>>,
) -> Result<(Case, Sha256), CaseError> {
    let manifest_path = dir.join("manifest.toml");
    let raw: RawManifest = parse_toml(&manifest_path, text)?;
    let ck = Check { file: &manifest_path };

    let mut hasher = Sha256::new();
    hasher.update(b"manifest.toml\0");
    hasher.update(text.as_bytes());

    // [flight_condition]
    let f = &raw.flight_condition;
    let sec = "flight_condition";
    let v = ck.positive(sec, "V", f.V)?;
    let rho = ck.positive(sec, "rho", f.rho)?;
    let mach = ck.required(sec, "mach", f.mach)?;
    if mach < 0.0 {
        return Err(ck.err(sec, "mach", format!("must be >= 0, got {mach}")));
    }
    // Gravity enters only the rigid-body equations: a case with rigid-body modes (a
    // derivatives-only case has six) needs g > 0; an elastic-only case may give g = 0.
    let derivatives_only = raw.modes.is_none() && raw.structure.is_none() && raw.aero.is_none();
    let has_rigid = derivatives_only || raw.modes.iter().flatten().any(|m| m.kind == "rigid");
    let g = ck.required(sec, "g", f.g)?;
    if has_rigid && g <= 0.0 {
        let why = if derivatives_only {
            "a derivatives-only case (six rigid-body modes)"
        } else {
            "a case with rigid-body modes ([[modes]] kind = \"rigid\")"
        };
        return Err(ck.err(sec, "g", format!("must be > 0 for {why}: rigid-body modes need gravity, got {g}")));
    }
    if g < 0.0 {
        return Err(ck.err(sec, "g", format!("must be >= 0, got {g}")));
    }
    let alpha0_deg = ck.required(sec, "alpha0_deg", f.alpha0_deg)?;
    let theta0_deg = ck.required(sec, "theta0_deg", f.theta0_deg)?;
    for (key, val) in [("alpha0_deg", alpha0_deg), ("theta0_deg", theta0_deg)] {
        if val.abs() >= 90.0 {
            return Err(ck.err(sec, key, format!("must lie in (-90, 90) degrees, got {val}")));
        }
    }
    let altitude_m = ck.optional(sec, "altitude_m", f.altitude_m)?;
    let flight = FlightCondition {
        v,
        rho,
        mach,
        g,
        alpha0_rad: alpha0_deg.to_radians(),
        theta0_rad: theta0_deg.to_radians(),
        altitude_m,
    };
    if let Some(q) = ck.optional(sec, "q_inf", f.q_inf)? {
        let q_calc = flight.q();
        if (q - q_calc).abs() > 1e-6 * q_calc {
            return Err(ck.err(sec, "q_inf", format!("{q} disagrees with rho V^2 / 2 = {q_calc}")));
        }
    }
    if let Some(gamma) = ck.optional(sec, "gamma0_deg", f.gamma0_deg)? {
        if (gamma - (theta0_deg - alpha0_deg)).abs() > 1e-9 {
            return Err(ck.err(
                sec,
                "gamma0_deg",
                format!("{gamma} disagrees with theta0_deg - alpha0_deg = {}", theta0_deg - alpha0_deg),
            ));
        }
    }

    // [reference]
    let r = &raw.reference;
    let sec = "reference";
    let c_ref = ck.positive(sec, "c_ref", r.c_ref)?;
    let b_semichord = match r.b_ref_semichord {
        Some(_) => ck.positive(sec, "b_ref_semichord", r.b_ref_semichord)?,
        None => c_ref / 2.0,
    };
    let reference = Reference {
        s: ck.positive_opt(sec, "S", r.S)?,
        c_ref,
        b_semichord,
        b_span: ck.positive_opt(sec, "b_span", r.b_span)?,
    };
    ck.optional(sec, "aspect_ratio", r.aspect_ratio)?;
    ck.optional(sec, "x_le_mac_from_nose", r.x_le_mac_from_nose)?;

    // [mass]
    let mass = raw.mass.as_ref().map(|m| validate_mass(&ck, m)).transpose()?;

    // [[controls]]
    let mut surfaces = Vec::new();
    for (i, c) in raw.controls.iter().flatten().enumerate() {
        let sec = format!("controls #{}", i + 1);
        if c.name.trim().is_empty() {
            return Err(ck.err(&sec, "name", "must not be empty"));
        }
        if surfaces.contains(&c.name) {
            return Err(ck.err(&sec, "name", format!("duplicate control surface '{}'", c.name)));
        }
        if let Some(idx) = c.index {
            if idx != i + 1 {
                return Err(ck.err(&sec, "index", format!("expected {}, got {idx}", i + 1)));
            }
        }
        for (key, vals) in [("hinge_axis_body", &c.hinge_axis_body), ("hinge_point_body", &c.hinge_point_body)] {
            if let Some(vals) = vals {
                if vals.len() != 3 {
                    return Err(ck.err(&sec, key, format!("must have 3 components, got {}", vals.len())));
                }
                for x in vals {
                    ck.finite(&sec, key, *x)?;
                }
            }
        }
        surfaces.push(c.name.clone());
    }

    // [[modes]], [structure], [aero]
    let modes = if derivatives_only {
        let m = mass.as_ref().ok_or_else(|| {
            ck.err("mass", "m", "a derivatives-only case (no [[modes]]/[structure]/[aero]) needs [mass]")
        })?;
        rigid_modes_from_mass(m)
    } else {
        let raw_modes = raw
            .modes
            .as_ref()
            .ok_or_else(|| ck.err("modes", "name", "a case with [structure] or [aero] needs [[modes]]"))?;
        validate_modes(&ck, raw_modes)?
    };
    let structure = raw.structure.as_ref().map(|s| validate_structure(&ck, dir, s, modes.len())).transpose()?;
    let aero = raw.aero.as_ref().map(|a| validate_aero(&ck, dir, a, text)).transpose()?;
    let sensors = validate_sensors(&ck, dir, raw.sensors.as_deref().unwrap_or_default(), derivatives_only)?;

    // derivatives.toml
    let deriv_path = dir.join("derivatives.toml");
    let derivatives = if let Some(dtext) = read_derivatives(&deriv_path) {
        let dtext = dtext?;
        hasher.update(b"derivatives.toml\0");
        hasher.update(dtext.as_bytes());
        // A derivatives-only case without [[controls]]: the [control.*] sections are the
        // surfaces (there is nothing else a [[controls]] block could say). A manifest that
        // lists controls is cross-checked against them.
        let define = derivatives_only && raw.controls.is_none();
        let d = load_derivatives(&deriv_path, &dtext, if define { None } else { Some(&surfaces) })?;
        if define {
            surfaces = d.controls.iter().map(|c| c.surface.clone()).collect();
        }
        if mass.is_none() {
            return Err(ck.err("mass", "m", "derivatives.toml is present, so [mass] is required"));
        }
        if reference.s.is_none() {
            return Err(ck.err("reference", "S", "derivatives.toml is present, so S is required"));
        }
        if reference.b_span.is_none() {
            return Err(ck.err("reference", "b_span", "derivatives.toml is present, so b_span is required"));
        }
        // Its rigid-body flight-dynamics model (six rigid-body modes from [mass]) has gravity
        // terms, even when [[modes]] lists elastic modes only.
        if g <= 0.0 {
            return Err(ck.err(
                "flight_condition",
                "g",
                format!("must be > 0 when derivatives.toml is present: rigid-body modes need gravity, got {g}"),
            ));
        }
        Some(d)
    } else {
        if derivatives_only {
            return Err(CaseError::Io {
                file: deriv_path,
                err: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "a derivatives-only case needs derivatives.toml",
                ),
            });
        }
        None
    };

    let thrust = raw
        .thrust
        .as_ref()
        .map(|t| validate_thrust(&ck, t, &surfaces, &sensors, derivatives.as_ref(), mass.as_ref(), &reference, &flight))
        .transpose()?;

    let case = Case {
        dir: dir.to_path_buf(),
        name: raw.model.name.clone(),
        flight,
        reference,
        mass,
        derivatives,
        modes,
        surfaces,
        derivatives_only,
        structure,
        aero,
        sensors,
        thrust,
        content_hash: String::new(),
    };
    Ok((case, hasher))
}

/// `[thrust]`: the engine. The trim throttle (which balances the trim drag, see
/// [`Thrust::trim_throttle`]) must lie in (0, 1], so the case needs its derivatives and mass.
#[allow(clippy::too_many_arguments)]
fn validate_thrust(
    ck: &Check,
    t: &RawThrust,
    surfaces: &[String],
    sensors: &[SensorSpec],
    derivatives: Option<&Derivatives>,
    mass: Option<&MassProps>,
    reference: &Reference,
    flight: &FlightCondition,
) -> Result<Thrust, CaseError> {
    let sec = "thrust";
    let max_n = ck.positive(sec, "max_n", t.max_n)?;
    let lag_s = ck.positive(sec, "lag_s", t.lag_s)?;
    let three = |key: &str, v: &Option<Vec<f64>>, default: [f64; 3]| -> Result<[f64; 3], CaseError> {
        match v {
            None => Ok(default),
            Some(v) => {
                let a: [f64; 3] = v
                    .as_slice()
                    .try_into()
                    .map_err(|_| ck.err(sec, key, format!("must have 3 components, got {}", v.len())))?;
                for x in a {
                    ck.finite(sec, key, x)?;
                }
                Ok(a)
            }
        }
    };
    let point_body_m = three("point_body_m", &t.point_body_m, [0.0; 3])?;
    let d = three("direction_body", &t.direction_body, [1.0, 0.0, 0.0])?;
    let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if norm == 0.0 {
        return Err(ck.err(sec, "direction_body", "must not be the zero vector"));
    }
    let direction_body = [d[0] / norm, d[1] / norm, d[2] / norm];
    if surfaces.iter().any(|s| s == THROTTLE_CHANNEL) {
        return Err(ck.err(
            sec,
            "max_n",
            format!("a control surface is named '{THROTTLE_CHANNEL}', the name of the engine's channel"),
        ));
    }
    if let Some(name) = &t.shape {
        if !sensors.iter().any(|s| &s.name == name) {
            let known: Vec<&str> = sensors.iter().map(|s| s.name.as_str()).collect();
            return Err(ck.err(
                sec,
                "shape",
                format!(
                    "'{name}' is not a [[sensors]] name ({})",
                    if known.is_empty() { "none".into() } else { known.join(", ") }
                ),
            ));
        }
    }
    let thrust = Thrust { max_n, point_body_m, direction_body, lag_s, shape: t.shape.clone() };
    let (Some(der), Some(m), Some(s_ref)) = (derivatives, mass, reference.s) else {
        return Err(ck.err(
            sec,
            "max_n",
            "an engine needs derivatives.toml and [mass]: its trim throttle balances the trim drag",
        ));
    };
    let trim = thrust.trim_throttle(flight, s_ref, der.cd0, m.m);
    if !(trim > 0.0 && trim <= 1.0) {
        return Err(ck.err(
            sec,
            "max_n",
            format!(
                "the trim throttle is {trim:.4} ({:.1} N of {max_n} N balance the trim drag): it must lie in (0, 1]",
                trim * max_n
            ),
        ));
    }
    Ok(thrust)
}

fn validate_sensors(
    ck: &Check,
    dir: &Path,
    raw: &[RawSensor],
    derivatives_only: bool,
) -> Result<Vec<SensorSpec>, CaseError> {
    let mut out: Vec<SensorSpec> = Vec::with_capacity(raw.len());
    for s in raw {
        let valid = !s.name.is_empty() && s.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !valid {
            return Err(ck.err(
                "sensors",
                "name",
                format!("'{}' must be non-empty ASCII letters, digits or '_' (it names outputs)", s.name),
            ));
        }
        if out.iter().any(|o| o.name == s.name) {
            return Err(ck.err("sensors", "name", format!("'{}' is listed twice", s.name)));
        }
        if derivatives_only {
            return Err(ck.err("sensors", "file", "sensor mode shapes need a case with [[modes]]"));
        }
        let position_body_m = match &s.position_body {
            None => None,
            Some(p) => {
                let p: [f64; 3] = p.as_slice().try_into().map_err(|_| {
                    ck.err("sensors", "position_body", format!("sensor '{}': must be 3 numbers (m)", s.name))
                })?;
                for v in p {
                    ck.finite("sensors", "position_body", v)?;
                }
                Some(p)
            }
        };
        out.push(SensorSpec {
            name: s.name.clone(),
            file: dir.join(&s.file),
            matrix: s.matrix.clone(),
            position_body_m,
        });
    }
    Ok(out)
}

fn validate_mass(ck: &Check, m: &RawMass) -> Result<MassProps, CaseError> {
    let sec = "mass";
    let mass = MassProps {
        m: ck.positive(sec, "m", m.m)?,
        ixx: ck.positive(sec, "Ixx", m.Ixx)?,
        iyy: ck.positive(sec, "Iyy", m.Iyy)?,
        izz: ck.positive(sec, "Izz", m.Izz)?,
        ixz: ck.optional(sec, "Ixz", m.Ixz)?.unwrap_or(0.0),
    };
    for (key, v) in [("Ixy", m.Ixy), ("Iyz", m.Iyz)] {
        if let Some(v) = ck.optional(sec, key, v)? {
            if v != 0.0 {
                return Err(ck.err(sec, key, format!("must be 0 (x-z plane of symmetry assumed), got {v}")));
            }
        }
    }
    for (key, v) in [
        ("cg_from_nose_x_aft", m.cg_from_nose_x_aft),
        ("cg_z_above_FRL", m.cg_z_above_FRL),
        ("cg_percent_mac", m.cg_percent_mac),
    ] {
        ck.optional(sec, key, v)?;
    }
    if mass.ixz * mass.ixz >= mass.ixx * mass.izz {
        return Err(ck.err(
            sec,
            "Ixz",
            format!(
                "Ixz^2 = {} must be < Ixx*Izz = {} (inertia tensor not positive definite)",
                mass.ixz * mass.ixz,
                mass.ixx * mass.izz
            ),
        ));
    }
    Ok(mass)
}

/// The six unit rigid-body modes of a derivatives-only case.
pub fn rigid_modes_from_mass(m: &MassProps) -> Vec<Mode> {
    let gm = [m.m, m.m, m.m, m.ixx, m.iyy, m.izz];
    RIGID_MODE_NAMES
        .iter()
        .zip(gm)
        .map(|(n, g)| Mode {
            name: n.to_string(),
            kind: ModeKind::Rigid,
            freq_hz: 0.0,
            generalized_mass: g,
            damping_zeta: None,
        })
        .collect()
}

fn validate_modes(ck: &Check, raw: &[RawMode]) -> Result<Vec<Mode>, CaseError> {
    let mut modes: Vec<Mode> = Vec::with_capacity(raw.len());
    let mut seen_elastic = false;
    for (i, m) in raw.iter().enumerate() {
        let sec = format!("modes #{}", i + 1);
        if let Some(idx) = m.index {
            if idx != i + 1 {
                return Err(ck.err(&sec, "index", format!("expected {}, got {idx}", i + 1)));
            }
        }
        if m.name.trim().is_empty() {
            return Err(ck.err(&sec, "name", "must not be empty"));
        }
        if modes.iter().any(|o| o.name == m.name) {
            return Err(ck.err(&sec, "name", format!("duplicate mode name '{}'", m.name)));
        }
        let kind = match m.kind.as_str() {
            "rigid" => {
                if seen_elastic {
                    return Err(ck.err(&sec, "kind", "rigid modes must come before elastic modes"));
                }
                ModeKind::Rigid
            }
            "elastic" => {
                seen_elastic = true;
                ModeKind::Elastic
            }
            other => return Err(ck.err(&sec, "kind", format!("must be 'rigid' or 'elastic', got '{other}'"))),
        };
        let gm = ck.positive(&sec, "generalized_mass", m.generalized_mass)?;
        let freq = ck.optional(&sec, "freq_hz", m.freq_hz)?.unwrap_or(0.0);
        if freq < 0.0 {
            return Err(ck.err(&sec, "freq_hz", format!("must be >= 0, got {freq}")));
        }
        ck.optional(&sec, "generalized_stiffness", m.generalized_stiffness)?;
        let zeta = ck.optional(&sec, "damping_zeta", m.damping_zeta)?;
        modes.push(Mode { name: m.name.clone(), kind, freq_hz: freq, generalized_mass: gm, damping_zeta: zeta });
    }
    Ok(modes)
}

fn validate_structure(ck: &Check, dir: &Path, s: &RawStructure, n_modes: usize) -> Result<StructureSpec, CaseError> {
    let sec = "structure";
    let file = s.file.as_ref().ok_or_else(|| ck.err(sec, "file", "missing required key"))?;
    if let Some(n) = s.n_modes {
        if n != n_modes {
            return Err(ck.err(sec, "n_modes", format!("{n} disagrees with the {n_modes} [[modes]] entries")));
        }
    }
    let zeta = ck.optional(sec, "structural_damping_zeta", s.structural_damping_zeta)?;
    Ok(StructureSpec {
        file: dir.join(file),
        matrices: s.matrices.clone().unwrap_or_default(),
        n_modes: s.n_modes,
        n_rigid: s.n_rigid,
        n_elastic: s.n_elastic,
        damping_zeta: zeta,
    })
}

fn validate_aero(ck: &Check, dir: &Path, t: &toml::Table, text: &str) -> Result<AeroSpec, CaseError> {
    let sec = "aero";
    let mut file = None;
    let mut sign = None;
    let mut mach = None;
    let mut k = None;
    let mut qhh = None;
    let mut qhc = None;
    let mut gust: Option<RawGust> = None;
    let mut extra = Vec::new();
    let bad_type = |key: &str, want: &str| ck.err(sec, key, format!("must be {want}"));
    for (key, val) in t {
        match key.as_str() {
            "method" | "k_definition" | "sign_note" | "note" | "description" => {
                if !val.is_str() {
                    return Err(bad_type(key, "a string"));
                }
            }
            "n_panels" => {}
            "file" => file = Some(val.as_str().ok_or_else(|| bad_type(key, "a string"))?.to_string()),
            "sign" => {
                sign = Some(match val.as_str() {
                    Some("nastran") => AeroSign::Nastran,
                    Some("zaero") => AeroSign::Zaero,
                    _ => return Err(ck.err(sec, key, format!("must be \"nastran\" or \"zaero\", got {val}"))),
                })
            }
            "mach" => {
                mach = Some(
                    val.as_float().or(val.as_integer().map(|i| i as f64)).ok_or_else(|| bad_type(key, "a number"))?,
                )
            }
            "k" => k = Some(float_list(ck, sec, key, val)?),
            "qhh_names" => qhh = Some(string_list(ck, sec, key, val)?),
            "qhc_names" => qhc = Some(string_list(ck, sec, key, val)?),
            "gust" => {
                let raw: RawGust = val
                    .clone()
                    .try_into()
                    .map_err(|e: toml::de::Error| ck.err("aero.gust", "", e.message().replace('\n', " ")))?;
                gust = Some(raw);
            }
            label => {
                if val.is_table() {
                    let raw: RawAeroMach = val.clone().try_into().map_err(|e: toml::de::Error| {
                        ck.err(&format!("aero.{label}"), "", e.message().replace('\n', " "))
                    })?;
                    extra.push((label.to_string(), raw));
                } else {
                    let line = text
                        .lines()
                        .position(|l| l.trim_start().starts_with(label) && l.contains('='))
                        .map(|p| format!(" (line {})", p + 1))
                        .unwrap_or_default();
                    return Err(ck.err(sec, label, format!("unknown key{line}")));
                }
            }
        }
    }
    let file = file.ok_or_else(|| ck.err(sec, "file", "missing required key"))?;
    let sign = sign.ok_or_else(|| ck.err(sec, "sign", "missing required key (\"nastran\" or \"zaero\")"))?;
    let mach = mach.ok_or_else(|| ck.err(sec, "mach", "missing required key"))?;
    let k = k.ok_or_else(|| ck.err(sec, "k", "missing required key"))?;
    let qhh = qhh.ok_or_else(|| ck.err(sec, "qhh_names", "missing required key"))?;
    let mut sets = vec![AeroMachSet {
        label: "aero".into(),
        mach,
        k: k.clone(),
        qhh_names: qhh,
        qhc_names: qhc.unwrap_or_default(),
        qhg_names: gust.as_ref().map(|g| g.qhg_names.clone()).unwrap_or_default(),
    }];
    for (label, raw) in extra {
        sets.push(AeroMachSet {
            label: format!("aero.{label}"),
            mach: raw.mach,
            k: raw.k.unwrap_or_else(|| k.clone()),
            qhh_names: raw.qhh_names,
            qhc_names: raw.qhc_names.unwrap_or_default(),
            qhg_names: raw.qhg_names.unwrap_or_default(),
        });
    }
    let gust = match &gust {
        None => {
            if let Some(s) = sets.iter().find(|s| !s.qhg_names.is_empty()) {
                return Err(ck.err(&s.label, "qhg_names", "given but the case has no [aero.gust]"));
            }
            None
        }
        Some(g) => {
            let mut axes = Vec::with_capacity(g.columns.len());
            for c in &g.columns {
                let a = crate::model::GustAxis::from_name(c).ok_or_else(|| {
                    ck.err("aero.gust", "columns", format!("unknown gust column '{c}' (known: w_gust, v_gust)"))
                })?;
                if axes.contains(&a) {
                    return Err(ck.err("aero.gust", "columns", format!("'{c}' is listed twice")));
                }
                axes.push(a);
            }
            if axes.is_empty() {
                return Err(ck.err("aero.gust", "columns", "must list at least one of w_gust, v_gust"));
            }
            if let Some(s) = sets.iter().find(|s| s.qhg_names.is_empty()) {
                return Err(ck.err(&s.label, "qhg_names", "missing: the case has [aero.gust] columns"));
            }
            Some(GustSpec { file: dir.join(&g.file), axes })
        }
    };
    for s in &sets {
        let sec = &s.label;
        if s.k.len() != s.qhh_names.len() {
            return Err(ck.err(sec, "qhh_names", format!("{} names for {} k values", s.qhh_names.len(), s.k.len())));
        }
        if !s.qhc_names.is_empty() && s.qhc_names.len() != s.k.len() {
            return Err(ck.err(sec, "qhc_names", format!("{} names for {} k values", s.qhc_names.len(), s.k.len())));
        }
        if !s.qhg_names.is_empty() && s.qhg_names.len() != s.k.len() {
            let sec = if s.label == "aero" { "aero.gust" } else { sec };
            return Err(ck.err(sec, "qhg_names", format!("{} names for {} k values", s.qhg_names.len(), s.k.len())));
        }
        for (i, w) in s.k.windows(2).enumerate() {
            if w[1] <= w[0] {
                return Err(ck.err(
                    sec,
                    "k",
                    format!("must be strictly increasing: k[{}] = {} after k[{}] = {}", i + 1, w[1], i, w[0]),
                ));
            }
        }
        if s.k.first().is_some_and(|&k0| k0 < 0.0) {
            return Err(ck.err(sec, "k", "reduced frequencies must be >= 0"));
        }
    }
    Ok(AeroSpec { file: dir.join(file), sign, sets, gust })
}

fn float_list(ck: &Check, sec: &str, key: &str, v: &toml::Value) -> Result<Vec<f64>, CaseError> {
    let arr = v.as_array().ok_or_else(|| ck.err(sec, key, "must be an array of numbers"))?;
    arr.iter()
        .map(|x| {
            let f = x
                .as_float()
                .or(x.as_integer().map(|i| i as f64))
                .ok_or_else(|| ck.err(sec, key, "must be an array of numbers"))?;
            ck.finite(sec, key, f)
        })
        .collect()
}

fn string_list(ck: &Check, sec: &str, key: &str, v: &toml::Value) -> Result<Vec<String>, CaseError> {
    let arr = v.as_array().ok_or_else(|| ck.err(sec, key, "must be an array of strings"))?;
    arr.iter()
        .map(|x| x.as_str().map(str::to_string).ok_or_else(|| ck.err(sec, key, "must be an array of strings")))
        .collect()
}

/// Parse and validate `derivatives.toml` against the manifest's surface list.
/// `surfaces`: the manifest's [[controls]] (every one needs a [control.<name>] section and no
/// other section is allowed), or None to take the surfaces from the [control.*] sections, in
/// file order.
fn load_derivatives(path: &Path, text: &str, surfaces: Option<&[String]>) -> Result<Derivatives, CaseError> {
    let raw: RawDerivativesFile = parse_toml(path, text)?;
    let ck = Check { file: path };
    let mut absent = Vec::new();
    let opt = |sec: &str, key: &str, v: Option<f64>, absent: &mut Vec<String>| -> Result<f64, CaseError> {
        match ck.optional(sec, key, v)? {
            Some(v) => Ok(v),
            None => {
                absent.push(format!("{sec}.{key}"));
                Ok(0.0)
            }
        }
    };
    let lo = &raw.longitudinal;
    let la = &raw.lateral;
    let (l, t) = ("longitudinal", "lateral");
    let mut d = Derivatives {
        cl0: ck.required(l, "CL0", lo.CL0)?,
        cd0: ck.required(l, "CD0", lo.CD0)?,
        cm0: ck.required(l, "Cm0", lo.Cm0)?,
        cl_alpha: ck.required(l, "CL_alpha", lo.CL_alpha)?,
        cd_alpha: ck.required(l, "CD_alpha", lo.CD_alpha)?,
        cm_alpha: ck.required(l, "Cm_alpha", lo.Cm_alpha)?,
        cl_q: ck.required(l, "CL_q", lo.CL_q)?,
        cm_q: ck.required(l, "Cm_q", lo.Cm_q)?,
        cd_q: opt(l, "CD_q", lo.CD_q, &mut absent)?,
        cl_alphadot: ck.required(l, "CL_alphadot", lo.CL_alphadot)?,
        cm_alphadot: ck.required(l, "Cm_alphadot", lo.Cm_alphadot)?,
        cl_u: ck.required(l, "CL_u", lo.CL_u)?,
        cd_u: ck.required(l, "CD_u", lo.CD_u)?,
        cm_u: ck.required(l, "Cm_u", lo.Cm_u)?,
        cy_beta: ck.required(t, "CY_beta", la.CY_beta)?,
        cl_beta: ck.required(t, "Cl_beta", la.Cl_beta)?,
        cn_beta: ck.required(t, "Cn_beta", la.Cn_beta)?,
        cy_p: ck.required(t, "CY_p", la.CY_p)?,
        cl_p: ck.required(t, "Cl_p", la.Cl_p)?,
        cn_p: ck.required(t, "Cn_p", la.Cn_p)?,
        cy_r: ck.required(t, "CY_r", la.CY_r)?,
        cl_r: ck.required(t, "Cl_r", la.Cl_r)?,
        cn_r: ck.required(t, "Cn_r", la.Cn_r)?,
        cy_betadot: opt(t, "CY_betadot", la.CY_betadot, &mut absent)?,
        cl_betadot: opt(t, "Cl_betadot", la.Cl_betadot, &mut absent)?,
        cn_betadot: opt(t, "Cn_betadot", la.Cn_betadot, &mut absent)?,
        controls: Vec::new(),
        absent_optional: Vec::new(),
    };
    let controls = raw.control.unwrap_or_default();
    let defined: Vec<String>;
    let surfaces: &[String] = match surfaces {
        Some(s) => s,
        None => {
            // File order of the [control.<name>] headers (the map is sorted by name).
            let pos = |name: &str| {
                text.find(&format!("[control.{name}]"))
                    .or_else(|| text.find(&format!("[control.\"{name}\"]")))
                    .unwrap_or(usize::MAX)
            };
            let mut names: Vec<String> = controls.keys().cloned().collect();
            names.sort_by_key(|n| pos(n));
            defined = names;
            &defined
        }
    };
    for name in controls.keys() {
        if !surfaces.contains(name) {
            return Err(ck.err(
                &format!("control.{name}"),
                "",
                format!("surface '{name}' is not among the manifest's [[controls]] ({})", surfaces.join(", ")),
            ));
        }
    }
    for name in surfaces {
        let sec = format!("control.{name}");
        let c = controls
            .get(name)
            .ok_or_else(|| ck.err(&sec, "", format!("no control derivatives for manifest surface '{name}'")))?;
        d.controls.push(ControlDerivatives {
            surface: name.clone(),
            cl: ck.required(&sec, "CL_delta", c.CL_delta)?,
            cd: ck.required(&sec, "CD_delta", c.CD_delta)?,
            cm: ck.required(&sec, "Cm_delta", c.Cm_delta)?,
            cy: ck.required(&sec, "CY_delta", c.CY_delta)?,
            cl_roll: ck.required(&sec, "Cl_delta", c.Cl_delta)?,
            cn: ck.required(&sec, "Cn_delta", c.Cn_delta)?,
            cl_dot: opt(&sec, "CL_deltadot", c.CL_deltadot, &mut absent)?,
            cd_dot: opt(&sec, "CD_deltadot", c.CD_deltadot, &mut absent)?,
            cm_dot: opt(&sec, "Cm_deltadot", c.Cm_deltadot, &mut absent)?,
            cy_dot: opt(&sec, "CY_deltadot", c.CY_deltadot, &mut absent)?,
            cl_roll_dot: opt(&sec, "Cl_deltadot", c.Cl_deltadot, &mut absent)?,
            cn_dot: opt(&sec, "Cn_deltadot", c.Cn_deltadot, &mut absent)?,
        });
    }
    d.absent_optional = absent;
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(rel: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    }

    /// `Case` has no `PartialEq`: compare its serialization (every field).
    fn json(case: &Case) -> serde_json::Value {
        serde_json::to_value(case).unwrap()
    }

    #[test]
    fn load_returns_the_complete_case() {
        let l = load(&fixture("config/cases/male-uav")).unwrap();
        let m = l.matrices.expect("male-uav has structure and aero tables");
        let n = l.case.modes.len();
        assert_eq!((m.structure.m.shape(), m.structure.k.shape()), ((n, n), (n, n)));
        assert_eq!(m.structure.sensors.len(), l.case.sensors.len());
        assert_eq!(m.aero.len(), l.case.aero.as_ref().unwrap().sets.len());
        assert_eq!(m.structure_file, l.case.structure.as_ref().unwrap().file);
        // A derivatives-only case names no matrix.
        let l = load(&fixture("tests/fixtures/cases/navion")).unwrap();
        assert!(l.case.derivatives_only && l.matrices.is_none());
    }

    /// `parse_case` on the files' texts gives what `load_case` gives on the directory.
    fn both(dir: &Path) -> Option<(Result<Case, CaseError>, Result<Case, CaseError>)> {
        let manifest = std::fs::read_to_string(dir.join("manifest.toml")).ok()?;
        let derivs = dir.join("derivatives.toml");
        let derivs = derivs.exists().then(|| std::fs::read_to_string(derivs).unwrap());
        Some((load_case(dir), parse_case(dir, &manifest, derivs.as_deref())))
    }

    #[test]
    fn parse_case_matches_load_case_on_good_cases() {
        // Derivatives-only: identical, content hash included.
        let dir = fixture("tests/fixtures/cases/navion");
        let (loaded, parsed) = both(&dir).unwrap();
        assert_eq!(json(&loaded.unwrap()), json(&parsed.unwrap()));
        // Modal case with OP4 files: identical but for the hash, which load_case extends with them.
        for case in ["config/cases/bah_plane", "config/cases/male-uav"] {
            let (loaded, parsed) = both(&fixture(case)).unwrap();
            let (loaded, mut parsed) = (loaded.unwrap(), parsed.unwrap());
            assert_ne!(loaded.content_hash, parsed.content_hash, "{case}");
            parsed.content_hash = loaded.content_hash.clone();
            assert_eq!(json(&loaded), json(&parsed), "{case}");
        }
    }

    /// A derivatives-only case without [[controls]] takes its surfaces from the [control.*]
    /// sections, in file order, and is otherwise the case that lists them.
    #[test]
    fn derivatives_only_case_without_controls_takes_its_surfaces_from_the_derivatives() {
        let listed = load_case(&fixture("tests/fixtures/cases/navion")).unwrap();
        let implied = load_case(&fixture("tests/fixtures/cases/navion_no_controls")).unwrap();
        assert_eq!(implied.surfaces, vec!["elevator", "aileron", "rudder"]);
        assert_eq!(implied.surfaces, listed.surfaces);
        assert_eq!(
            serde_json::to_value(&implied.derivatives).unwrap(),
            serde_json::to_value(&listed.derivatives).unwrap()
        );
    }

    /// g = 0: accepted without rigid-body modes, refused with them, in a derivatives-only case
    /// and with a derivatives.toml (whose flight dynamics are rigid-body motion).
    #[test]
    fn gravity_may_be_zero_only_without_rigid_body_modes() {
        let dir = fixture("tests/fixtures/bad_inputs/op4/ok");
        let elastic = std::fs::read_to_string(dir.join("manifest.toml")).unwrap().replace("g = 9.80665", "g = 0.0");
        assert_eq!(parse_case(&dir, &elastic, None).unwrap().flight.g, 0.0);
        let negative = elastic.replace("g = 0.0", "g = -1.0");
        let e = parse_case(&dir, &negative, None).unwrap_err().to_string();
        assert!(e.contains("[flight_condition] g: must be >= 0, got -1"), "{e}");

        let rigid = elastic.replace("kind = \"elastic\"\nfreq_hz = 3.183", "kind = \"rigid\"\nfreq_hz = 0.0");
        assert_ne!(rigid, elastic);
        let e = parse_case(&dir, &rigid, None).unwrap_err().to_string();
        assert!(e.contains("[flight_condition] g: must be > 0 for a case with rigid-body modes"), "{e}");
        assert!(e.contains("rigid-body modes need gravity, got 0"), "{e}");

        let navion = fixture("tests/fixtures/cases/navion");
        let manifest = std::fs::read_to_string(navion.join("manifest.toml")).unwrap();
        let derivs = std::fs::read_to_string(navion.join("derivatives.toml")).unwrap();
        let zero = manifest.replace("g = 32.2", "g = 0.0");
        assert_ne!(zero, manifest);
        let e = parse_case(&navion, &zero, Some(&derivs)).unwrap_err().to_string();
        assert!(e.contains("[flight_condition] g: must be > 0 for a derivatives-only case"), "{e}");

        // Elastic modes only, but a derivatives.toml: the flight-dynamics model is rigid-body.
        let controls = manifest.find("[[controls]]").expect("navion has [[controls]]");
        let with_modes = format!(
            "{}\n{}\n[[modes]]\nname = \"bend\"\nkind = \"elastic\"\nfreq_hz = 3.0\ngeneralized_mass = 1.0\n",
            &manifest[..controls].replace("g = 32.2", "g = 0.0"),
            &manifest[controls..]
        );
        let e = parse_case(&navion, &with_modes, Some(&derivs)).unwrap_err().to_string();
        assert!(e.contains("[flight_condition] g: must be > 0 when derivatives.toml is present"), "{e}");
        let ok = with_modes.replace("g = 0.0", "g = 32.2");
        assert!(parse_case(&navion, &ok, Some(&derivs)).is_ok());
    }

    #[test]
    fn parse_case_matches_load_case_on_bad_cases() {
        let mut compared = 0;
        for set in
            ["tests/fixtures/bad_cases", "tests/fixtures/bad_inputs/manifest", "tests/fixtures/bad_inputs/derivatives"]
        {
            let Ok(entries) = std::fs::read_dir(fixture(set)) else { continue };
            for entry in entries {
                let dir = entry.unwrap().path();
                let Some((loaded, parsed)) = both(&dir) else { continue };
                // parse_case does not read the OP4 files, so only load_case sees them missing.
                if let Err(CaseError::Invalid { key, message, .. }) = &loaded {
                    if key.ends_with("] file") && message.starts_with("cannot read") && parsed.is_ok() {
                        continue;
                    }
                }
                // Same outcome, same error text.
                let (loaded, parsed) = (loaded.map(|c| c.name), parsed.map(|c| c.name));
                let (loaded, parsed) = (loaded.map_err(|e| e.to_string()), parsed.map_err(|e| e.to_string()));
                assert_eq!(loaded, parsed, "{}", dir.display());
                compared += 1;
            }
        }
        assert!(compared >= 15, "only {compared} bad cases compared");
    }
}
