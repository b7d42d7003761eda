//! The assembled-model artifact: everything a plant needs (A, B, C, D; state, input and output
//! names with units; trim; the case's content hash; provenance), independent of the step size,
//! as one JSON file with a format name and version. The daemon loads it; `aeroplant export`
//! turns it into numpy `.npz` or plain JSON for python-control users.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::statespace::ContinuousModel;

/// Format identifier written into every artifact.
pub const FORMAT: &str = "aeroplant-model";
/// Artifact format version. v1: initial (ContinuousModel + provenance). v2: the provenance
/// also carries the fit's physics-chosen range, weights and lags (`fit_choices`) and the fit
/// gate's figures (`gate`); a version-1 file is still read (both fields absent). v3: modal
/// outputs are named as on the wire (`eta_<j>`, `eta_dot_<j>` with the mode name as `label`;
/// v1/v2 said `xi:<mode>`, `xidot:<mode>`) and nondimensional units are `1` (was `-`); older
/// files are renamed on reading ([`migrate_output_names`]). v4: the model family (`family`:
/// the fitted matrices before derivative substitution, structure, mode selection, reference
/// data and trim law) so that a plant can move the model through the flight envelope; older
/// files still load and run at their one condition.
pub const FORMAT_VERSION: u32 = 4;
/// Oldest format version this build reads.
pub const MIN_FORMAT_VERSION: u32 = 1;

/// Where a model came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    pub case: String,
    pub case_dir: String,
    pub case_hash: String,
    pub scenario: String,
    /// Modes in the state, ξ order.
    pub modes: Vec<String>,
    pub n_lag_states: usize,
    /// RFA method and lag roots, when a fit was made.
    pub fit_method: Option<String>,
    pub lag_roots: Vec<f64>,
    pub fit_max_error: Option<f64>,
    /// What the physics-chosen fit chose (range, weights, lags); None for a manual fit or no fit.
    #[serde(default)]
    pub fit_choices: Option<crate::rfa::policy::PhysicsFitReport>,
    /// The fit gate's figures (root and response errors against the tabulated equation).
    #[serde(default)]
    pub gate: Option<crate::analysis::gate::GateReport>,
    /// The gust columns' fit error (when the model has gust inputs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gust_fit: Option<crate::unified::aeroelastic::GustFit>,
    pub generator: String,
}

/// The artifact file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelArtifact {
    pub format: String,
    pub format_version: u32,
    pub provenance: Provenance,
    pub model: ContinuousModel,
    /// The model at any flight condition of the case (v4; None in older files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<crate::envelope::ModelFamily>,
}

#[derive(Debug, Error)]
pub enum ArtifactError {
    #[error("{file}: cannot read: {err}")]
    Io { file: PathBuf, err: std::io::Error },
    #[error("{file}: not an aeroplant model artifact: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: format '{found}' is not '{FORMAT}'")]
    Format { file: PathBuf, found: String },
    #[error("{file}: format_version {found} is not supported (this build reads versions {MIN_FORMAT_VERSION} to {FORMAT_VERSION})")]
    Version { file: PathBuf, found: u32 },
    #[error("{file}: {field}: {message}")]
    Invalid { file: PathBuf, field: String, message: String },
}

impl ModelArtifact {
    pub fn new(provenance: Provenance, model: ContinuousModel) -> Self {
        ModelArtifact { format: FORMAT.into(), format_version: FORMAT_VERSION, provenance, model, family: None }
    }

    pub fn with_family(mut self, family: crate::envelope::ModelFamily) -> Self {
        self.family = Some(family);
        self
    }

    /// A short hash of the model matrices and names (for `info` replies).
    pub fn model_hash(&self) -> String {
        use sha2::{Digest, Sha256};
        let bytes = serde_json::to_vec(&self.model).unwrap_or_default();
        Sha256::digest(bytes).iter().take(8).map(|b| format!("{b:02x}")).collect()
    }

    pub fn write(&self, path: &Path) -> Result<(), ArtifactError> {
        let text = serde_json::to_string(self)
            .map_err(|e| ArtifactError::Parse { file: path.into(), message: e.to_string() })?;
        std::fs::write(path, text).map_err(|err| ArtifactError::Io { file: path.into(), err })
    }

    pub fn read(path: &Path) -> Result<ModelArtifact, ArtifactError> {
        let text = std::fs::read_to_string(path).map_err(|err| ArtifactError::Io { file: path.into(), err })?;
        // Check format and version before the full structure, so an old or foreign file gets
        // the right message.
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| ArtifactError::Parse { file: path.into(), message: e.to_string() })?;
        let format = v.get("format").and_then(|f| f.as_str()).unwrap_or("<missing>");
        if format != FORMAT {
            return Err(ArtifactError::Format { file: path.into(), found: format.to_string() });
        }
        let invalid =
            |field: &str, message: String| ArtifactError::Invalid { file: path.into(), field: field.into(), message };
        let version = match v.get("format_version") {
            None => return Err(invalid("format_version", "missing".into())),
            Some(x) => x
                .as_u64()
                .and_then(|n| u32::try_from(n).ok())
                .ok_or_else(|| invalid("format_version", format!("must be a non-negative integer, got {x}")))?,
        };
        if !(MIN_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
            return Err(ArtifactError::Version { file: path.into(), found: version });
        }
        let mut a = ModelArtifact::deserialize(&v).map_err(|e| match failing_field(&v) {
            Some((field, message)) => invalid(&field, message),
            None => ArtifactError::Parse { file: path.into(), message: e.to_string() },
        })?;
        if version < 3 {
            migrate_output_names(&mut a.model);
        }
        a.validate(path)?;
        Ok(a)
    }

    /// Shapes agree with the name lists; every entry finite.
    pub fn validate(&self, path: &Path) -> Result<(), ArtifactError> {
        let m = &self.model;
        let bad =
            |field: &str, message: String| ArtifactError::Invalid { file: path.into(), field: field.into(), message };
        let (n, ni, no) = (m.states.len(), m.inputs.len(), m.outputs.len());
        for (name, mat, r, c) in
            [("model.a", &m.a, n, n), ("model.b", &m.b, n, ni), ("model.c", &m.c, no, n), ("model.d", &m.d, no, ni)]
        {
            if mat.shape() != (r, c) {
                return Err(bad(name, format!("is {}x{} but the name lists need {r}x{c}", mat.nrows(), mat.ncols())));
            }
            if let Some(pos) = mat.iter().position(|x| !x.is_finite()) {
                return Err(bad(name, format!("non-finite entry at column-major position {pos}")));
            }
        }
        if ni != 3 * m.n_channels() {
            return Err(bad(
                "model.inputs",
                format!(
                    "{ni} inputs for {} surfaces and {} gust axes (expected value, rate and acceleration each)",
                    m.surfaces.len(),
                    m.gusts.len()
                ),
            ));
        }
        if m.n_sensor_outputs > no {
            return Err(bad(
                "model.n_sensor_outputs",
                format!("{} but the model has {no} outputs", m.n_sensor_outputs),
            ));
        }
        Ok(())
    }
}

/// The dotted name of the first field of an artifact that does not deserialize, with the
/// error (serde_json's own errors from a `Value` name neither the field nor its parent).
/// `None` when every field checked here is fine (the error is then about the top level).
fn failing_field(v: &serde_json::Value) -> Option<(String, String)> {
    use crate::statespace::{rows, Signal, Trim};
    type Check = fn(&serde_json::Value) -> Option<String>;
    type Fields = &'static [(&'static str, Check)];
    fn de<T: serde::de::DeserializeOwned>(v: &serde_json::Value) -> Option<String> {
        T::deserialize(v).err().map(|e| e.to_string())
    }
    fn matrix(v: &serde_json::Value) -> Option<String> {
        rows::deserialize(v).err().map(|e| e.to_string())
    }
    let provenance: Fields = &[
        ("case", de::<String>),
        ("case_dir", de::<String>),
        ("case_hash", de::<String>),
        ("scenario", de::<String>),
        ("modes", de::<Vec<String>>),
        ("n_lag_states", de::<usize>),
        ("fit_method", de::<Option<String>>),
        ("lag_roots", de::<Vec<f64>>),
        ("fit_max_error", de::<Option<f64>>),
        ("generator", de::<String>),
    ];
    let model: Fields = &[
        ("a", matrix),
        ("b", matrix),
        ("c", matrix),
        ("d", matrix),
        ("states", de::<Vec<Signal>>),
        ("inputs", de::<Vec<Signal>>),
        ("outputs", de::<Vec<Signal>>),
        ("surfaces", de::<Vec<String>>),
        ("scenario", de::<String>),
        ("trim", de::<Trim>),
    ];
    let sections: [(&str, Fields, Check); 2] =
        [("provenance", provenance, de::<Provenance>), ("model", model, de::<ContinuousModel>)];
    for (section, fields, whole) in sections {
        let Some(sv) = v.get(section) else { continue };
        for (key, check) in fields {
            if let Some(message) = sv.get(*key).and_then(check) {
                return Some((format!("{section}.{key}"), message));
            }
        }
        // A missing or unknown field: serde's message names it.
        if let Some(message) = whole(sv) {
            return Some((section.to_string(), message));
        }
    }
    None
}

/// Renames the outputs of a format v1/v2 model to the v3 (wire) names: `xi:<mode>` →
/// `eta_<j>`, `xidot:<mode>` → `eta_dot_<j>` (j counted over the modal outputs, labelled with the
/// mode), unit `-` → `1` (also `-/s` → `1/s`), in outputs and states.
pub fn migrate_output_names(m: &mut ContinuousModel) {
    let unit = |u: &str| match u {
        "-" => "1".to_string(),
        "-/s" => "1/s".to_string(),
        u => u.to_string(),
    };
    let (mut xi, mut xidot) = (0usize, 0usize);
    for o in &mut m.outputs {
        o.unit = unit(&o.unit);
        if let Some(mode) = o.name.strip_prefix("xi:") {
            xi += 1;
            *o = crate::statespace::Signal::labelled(aeroplant_proto::outputs::modal_coordinate(xi), &o.unit, mode);
        } else if let Some(mode) = o.name.strip_prefix("xidot:") {
            xidot += 1;
            *o = crate::statespace::Signal::labelled(aeroplant_proto::outputs::modal_rate(xidot), &o.unit, mode);
        }
    }
    for s in &mut m.states {
        s.unit = unit(&s.unit);
    }
}
