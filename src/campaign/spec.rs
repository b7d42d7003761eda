//! The campaign spec file (TOML), read once into the validated [`CampaignSpec`]: the raw serde
//! structs (`deny_unknown_fields`, so a misspelt key is an error naming it) and the checks that
//! turn them into typed run sets. Every error is one line naming the file and the key. The
//! format is documented in `docs/campaigns.md`; the checks that need the plant (surface and
//! signal names, the turbulence at the model's airspeed) are in [`super::runs`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::CampaignError;

/// A controller in the loop of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Controller {
    /// Open loop: the run's commands (trim, a doublet, an input file) go to the plant.
    None,
    /// The example controller (`aeroplant-law`, the bundled gains) holds θ = φ = 0; the run's
    /// command increments over trim are added to its command.
    Example,
}

impl Controller {
    pub fn as_str(self) -> &'static str {
        match self {
            Controller::None => "none",
            Controller::Example => "example",
        }
    }
}

/// The discrete-gust amplitude of a gust set.
#[derive(Debug, Clone, PartialEq)]
pub enum GustAmplitude {
    /// Peaks U, m/s true airspeed (one run per value).
    Values(Vec<f64>),
    /// The CS-25.341(a) design gust at `alt_m`, with alleviation factor `f_g` (None: the
    /// grammar's default).
    Cs25 { alt_m: f64, f_g: Option<f64> },
}

/// What a run set varies.
#[derive(Debug, Clone, PartialEq)]
pub enum SetKind {
    /// `--turbulence MODEL:<intensity>,seed=S` for each seed; `intensity` is the grammar's
    /// keys without the seed (e.g. `level=moderate,alt=300`).
    Turbulence { model: String, intensity: String, seeds: Vec<u64> },
    /// `--gust 1-cos:axis=A,H=..,U=..,t0=..` for each H × U.
    Gust { axis: Option<String>, h_m: Vec<f64>, amplitude: GustAmplitude, t0_s: Option<f64> },
    /// `--doublet SURFACE,A,START,WIDTH` for each surface × amplitude.
    Doublet { surfaces: Vec<String>, amplitudes_rad: Vec<f64>, start_s: f64, width_s: f64 },
    /// `--input FILE` for each file.
    Input { files: Vec<PathBuf> },
}

/// One `[[turbulence]]`, `[[gust]]`, `[[doublet]]` or `[[input]]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSet {
    /// `turbulence[0]`, `gust[1]`, ... (the key errors name).
    pub key: String,
    pub duration_s: f64,
    /// Each parameter combination runs once per controller, in this order.
    pub controllers: Vec<Controller>,
    pub kind: SetKind,
}

/// Exceedance levels: per signal (absolute, in the signal's unit), else the default fractions
/// of the run's own peak |value|.
#[derive(Debug, Clone, PartialEq)]
pub struct Exceedance {
    pub default_fractions: Vec<f64>,
    pub levels: BTreeMap<String, Vec<f64>>,
}

/// A validated campaign spec.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignSpec {
    /// The spec file (as given).
    pub source: PathBuf,
    /// The model artifact (relative paths resolved against the spec file's directory).
    pub model: PathBuf,
    /// The plant config (`simulate --config`); None: the built-in defaults.
    pub config: Option<PathBuf>,
    /// `simulate --rate`.
    pub rate_hz: Option<f64>,
    /// `simulate --allow-unstable`.
    pub allow_unstable: bool,
    pub sets: Vec<RunSet>,
    pub exceedance: Exceedance,
    /// Flight conditions (`assemble --at` points: `V=<m/s>[,altitude=<m>|,rho=<kg/m³>]`); every
    /// run is flown at each, on the model the artifact's family gives there. Empty: the model's
    /// own condition.
    pub conditions: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    model: String,
    config: Option<String>,
    rate_hz: Option<f64>,
    #[serde(default)]
    allow_unstable: bool,
    duration_s: Option<f64>,
    controller: Option<toml::Value>,
    #[serde(default)]
    turbulence: Vec<RawTurbulence>,
    #[serde(default)]
    gust: Vec<RawGust>,
    #[serde(default)]
    doublet: Vec<RawDoublet>,
    #[serde(default)]
    input: Vec<RawInput>,
    exceedance: Option<RawExceedance>,
    conditions: Option<Vec<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTurbulence {
    model: String,
    level: Option<String>,
    alt: Option<f64>,
    sigma: Option<f64>,
    #[serde(rename = "L")]
    l: Option<f64>,
    axes: Option<String>,
    seeds: toml::Value,
    duration_s: Option<f64>,
    controller: Option<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGust {
    axis: Option<String>,
    #[serde(rename = "H")]
    h: toml::Value,
    #[serde(rename = "U")]
    u: toml::Value,
    alt: Option<f64>,
    #[serde(rename = "Fg")]
    f_g: Option<f64>,
    t0: Option<f64>,
    duration_s: Option<f64>,
    controller: Option<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDoublet {
    surface: toml::Value,
    amplitude: toml::Value,
    start: f64,
    width: f64,
    duration_s: Option<f64>,
    controller: Option<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInput {
    file: toml::Value,
    duration_s: Option<f64>,
    controller: Option<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExceedance {
    default_fractions: Option<Vec<f64>>,
    #[serde(default)]
    levels: BTreeMap<String, toml::Value>,
}

/// A number, a list of numbers, or `{ from, to, count }` (count values from `from` to `to`
/// inclusive, evenly spaced).
fn numbers(v: &toml::Value) -> Result<Vec<f64>, String> {
    let one = |v: &toml::Value| match v {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(format!("'{other}' is not a number")),
    };
    let out = match v {
        toml::Value::Array(a) => a.iter().map(one).collect::<Result<Vec<_>, _>>()?,
        toml::Value::Table(t) => {
            let get = |k: &str| t.get(k).ok_or_else(|| format!("a range needs '{k}' (from, to, count)"));
            if let Some(k) = t.keys().find(|k| !["from", "to", "count"].contains(&k.as_str())) {
                return Err(format!("unknown range key '{k}' (from, to, count)"));
            }
            let (from, to) = (one(get("from")?)?, one(get("to")?)?);
            let count = match get("count")? {
                toml::Value::Integer(n) if *n >= 1 => *n as usize,
                other => return Err(format!("count: '{other}' is not a whole number >= 1")),
            };
            if count == 1 {
                vec![from]
            } else {
                (0..count).map(|i| from + (to - from) * i as f64 / (count - 1) as f64).collect()
            }
        }
        v => vec![one(v)?],
    };
    if out.is_empty() {
        return Err("an empty list".into());
    }
    if let Some(x) = out.iter().find(|x| !x.is_finite()) {
        return Err(format!("{x} is not finite"));
    }
    Ok(out)
}

/// A seed, a list of seeds, or `{ from, count }` (from, from + 1, ..., from + count − 1).
fn seeds(v: &toml::Value) -> Result<Vec<u64>, String> {
    let one = |v: &toml::Value| match v {
        toml::Value::Integer(i) if *i >= 0 => Ok(*i as u64),
        other => Err(format!("'{other}' is not a seed (a whole number >= 0)")),
    };
    let out = match v {
        toml::Value::Array(a) => a.iter().map(one).collect::<Result<Vec<_>, _>>()?,
        toml::Value::Table(t) => {
            if let Some(k) = t.keys().find(|k| !["from", "count"].contains(&k.as_str())) {
                return Err(format!("unknown range key '{k}' (from, count)"));
            }
            let from = one(t.get("from").ok_or("a range needs 'from' and 'count'")?)?;
            let count = one(t.get("count").ok_or("a range needs 'from' and 'count'")?)?;
            (from..from + count).collect()
        }
        v => vec![one(v)?],
    };
    if out.is_empty() {
        return Err("no seeds".into());
    }
    Ok(out)
}

/// A string or a list of strings.
fn strings(v: &toml::Value) -> Result<Vec<String>, String> {
    let one = |v: &toml::Value| match v {
        toml::Value::String(s) if !s.trim().is_empty() => Ok(s.trim().to_string()),
        other => Err(format!("'{other}' is not a name")),
    };
    let out = match v {
        toml::Value::Array(a) => a.iter().map(one).collect::<Result<Vec<_>, _>>()?,
        v => vec![one(v)?],
    };
    if out.is_empty() {
        return Err("an empty list".into());
    }
    Ok(out)
}

fn controllers(v: &toml::Value) -> Result<Vec<Controller>, String> {
    strings(v)?
        .iter()
        .map(|s| match s.as_str() {
            "none" => Ok(Controller::None),
            "example" => Ok(Controller::Example),
            other => Err(format!("'{other}' is not one of: none, example")),
        })
        .collect()
}

/// A spec value that is part of a `simulate` argument must not break its grammar.
fn grammar_word(s: &str) -> Result<(), String> {
    match s.chars().find(|c| matches!(c, ',' | ':' | '=') || c.is_whitespace()) {
        Some(c) => Err(format!("'{s}' contains '{c}'")),
        None => Ok(()),
    }
}

/// Reads and validates a spec file.
pub fn load(path: &Path) -> Result<CampaignSpec, CampaignError> {
    let text = std::fs::read_to_string(path).map_err(|e| CampaignError::io(path, e))?;
    parse(&text, path)
}

/// Validates spec text; `path` names the file in errors and anchors its relative paths.
pub fn parse(text: &str, path: &Path) -> Result<CampaignSpec, CampaignError> {
    let file = path.display().to_string();
    let raw: RawSpec = toml::from_str(text).map_err(|e| CampaignError::Toml {
        file: file.clone(),
        line: e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1).unwrap_or(1),
        message: e.message().replace('\n', " "),
    })?;
    let bad = |key: &str, message: String| CampaignError::Spec { file: file.clone(), key: key.to_string(), message };
    let dir = path.parent().unwrap_or(Path::new("."));
    let resolve = |p: &str| if Path::new(p).is_absolute() { PathBuf::from(p) } else { dir.join(p) };
    let positive = |key: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(key, format!("must be > 0, got {v}")))
        }
    };
    if let Some(r) = raw.rate_hz {
        positive("rate_hz", r)?;
    }
    let duration = |key: &str, d: Option<f64>| -> Result<f64, CampaignError> {
        match d.or(raw.duration_s) {
            Some(v) => positive(&format!("{key}.duration_s"), v),
            None => Err(bad(&format!("{key}.duration_s"), "no duration (give it here or at the top level)".into())),
        }
    };
    let top_controllers = match &raw.controller {
        Some(v) => controllers(v).map_err(|m| bad("controller", m))?,
        None => vec![Controller::None],
    };
    let set_controllers = |key: &str, v: &Option<toml::Value>| match v {
        Some(v) => controllers(v).map_err(|m| bad(&format!("{key}.controller"), m)),
        None => Ok(top_controllers.clone()),
    };
    let mut sets = Vec::new();
    for (i, t) in raw.turbulence.iter().enumerate() {
        let key = format!("turbulence[{i}]");
        if !matches!(t.model.as_str(), "dryden" | "vonkarman") {
            return Err(bad(&format!("{key}.model"), format!("'{}' is not one of: dryden, vonkarman", t.model)));
        }
        let mut parts = Vec::new();
        match (&t.level, t.alt, t.sigma, t.l) {
            (Some(level), Some(alt), None, None) => {
                grammar_word(level).map_err(|m| bad(&format!("{key}.level"), m))?;
                parts.push(format!("level={level}"));
                parts.push(format!("alt={alt:?}"));
            }
            (None, None, Some(sigma), Some(l)) => {
                parts.push(format!("sigma={sigma:?}"));
                parts.push(format!("L={l:?}"));
            }
            _ => return Err(bad(&key, "give level and alt, or sigma and L".into())),
        }
        if let Some(axes) = &t.axes {
            grammar_word(axes).map_err(|m| bad(&format!("{key}.axes"), m))?;
            parts.push(format!("axes={axes}"));
        }
        sets.push(RunSet {
            duration_s: duration(&key, t.duration_s)?,
            controllers: set_controllers(&key, &t.controller)?,
            kind: SetKind::Turbulence {
                model: t.model.clone(),
                intensity: parts.join(","),
                seeds: seeds(&t.seeds).map_err(|m| bad(&format!("{key}.seeds"), m))?,
            },
            key,
        });
    }
    for (i, g) in raw.gust.iter().enumerate() {
        let key = format!("gust[{i}]");
        if let Some(a) = &g.axis {
            if !matches!(a.as_str(), "vertical" | "lateral") {
                return Err(bad(&format!("{key}.axis"), format!("'{a}' is not one of: vertical, lateral")));
            }
        }
        let h_m = numbers(&g.h).map_err(|m| bad(&format!("{key}.H"), m))?;
        let amplitude = match &g.u {
            toml::Value::String(s) if s == "cs25" => {
                let alt_m = g.alt.ok_or_else(|| bad(&format!("{key}.alt"), "U = \"cs25\" needs alt (m)".into()))?;
                GustAmplitude::Cs25 { alt_m, f_g: g.f_g }
            }
            toml::Value::String(s) => {
                return Err(bad(&format!("{key}.U"), format!("'{s}' is not a number or \"cs25\"")))
            }
            v => {
                if g.alt.is_some() || g.f_g.is_some() {
                    return Err(bad(&key, "alt and Fg only apply with U = \"cs25\"".into()));
                }
                GustAmplitude::Values(numbers(v).map_err(|m| bad(&format!("{key}.U"), m))?)
            }
        };
        sets.push(RunSet {
            duration_s: duration(&key, g.duration_s)?,
            controllers: set_controllers(&key, &g.controller)?,
            kind: SetKind::Gust { axis: g.axis.clone(), h_m, amplitude, t0_s: g.t0 },
            key,
        });
    }
    for (i, d) in raw.doublet.iter().enumerate() {
        let key = format!("doublet[{i}]");
        let surfaces = strings(&d.surface).map_err(|m| bad(&format!("{key}.surface"), m))?;
        for s in &surfaces {
            grammar_word(s).map_err(|m| bad(&format!("{key}.surface"), m))?;
        }
        if !(d.start.is_finite() && d.start >= 0.0) {
            return Err(bad(&format!("{key}.start"), format!("must be >= 0, got {}", d.start)));
        }
        sets.push(RunSet {
            duration_s: duration(&key, d.duration_s)?,
            controllers: set_controllers(&key, &d.controller)?,
            kind: SetKind::Doublet {
                surfaces,
                amplitudes_rad: numbers(&d.amplitude).map_err(|m| bad(&format!("{key}.amplitude"), m))?,
                start_s: d.start,
                width_s: positive(&format!("{key}.width"), d.width)?,
            },
            key,
        });
    }
    for (i, inp) in raw.input.iter().enumerate() {
        let key = format!("input[{i}]");
        let files = strings(&inp.file).map_err(|m| bad(&format!("{key}.file"), m))?;
        sets.push(RunSet {
            duration_s: duration(&key, inp.duration_s)?,
            controllers: set_controllers(&key, &inp.controller)?,
            kind: SetKind::Input { files: files.iter().map(|f| resolve(f)).collect() },
            key,
        });
    }
    if sets.is_empty() {
        return Err(bad("runs", "no [[turbulence]], [[gust]], [[doublet]] or [[input]] table".into()));
    }
    let mut exceedance = Exceedance {
        default_fractions: crate::defaults::CAMPAIGN_EXCEEDANCE_FRACTIONS.to_vec(),
        levels: BTreeMap::new(),
    };
    if let Some(e) = raw.exceedance {
        if let Some(f) = e.default_fractions {
            if let Some(x) = f.iter().find(|x| !(x.is_finite() && **x > 0.0 && **x <= 1.0)) {
                return Err(bad("exceedance.default_fractions", format!("{x} is not in (0, 1]")));
            }
            exceedance.default_fractions = f;
        }
        for (signal, v) in &e.levels {
            let key = format!("exceedance.levels.{signal}");
            let l = numbers(v).map_err(|m| bad(&key, m))?;
            if let Some(x) = l.iter().find(|x| **x < 0.0) {
                return Err(bad(&key, format!("{x}: a level is a value of |signal|, >= 0")));
            }
            exceedance.levels.insert(signal.clone(), l);
        }
    }
    let conditions = raw.conditions.unwrap_or_default();
    for (i, c) in conditions.iter().enumerate() {
        crate::envelope::point::PointSpec::parse(c)
            .and_then(|p| p.validate())
            .map_err(|e| bad(&format!("conditions[{i}]"), format!("'{c}': {e}")))?;
    }
    Ok(CampaignSpec {
        source: path.to_path_buf(),
        model: resolve(&raw.model),
        config: raw.config.as_deref().map(resolve),
        rate_hz: raw.rate_hz,
        allow_unstable: raw.allow_unstable,
        sets,
        exceedance,
        conditions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse(text, Path::new("c.toml")).unwrap_err().to_string()
    }

    #[test]
    fn ranges_lists_and_bad_keys() {
        let s = parse(
            "model = \"m.json\"\nduration_s = 2\n[[gust]]\nH = { from = 9, to = 107, count = 3 }\nU = 5\n\
             [[turbulence]]\nmodel = \"dryden\"\nlevel = \"light\"\nalt = 300\nseeds = { from = 4, count = 2 }\n",
            Path::new("dir/c.toml"),
        )
        .unwrap();
        assert_eq!(s.model, Path::new("dir/m.json"));
        assert!(matches!(&s.sets[1].kind, SetKind::Gust { h_m, .. } if *h_m == [9.0, 58.0, 107.0]));
        assert!(matches!(&s.sets[0].kind, SetKind::Turbulence { seeds, .. } if *seeds == [4, 5]));
        assert!(err("model = \"m\"\nduration = 1\n").contains("c.toml: line 2: unknown field `duration`"));
        assert_eq!(
            err("model = \"m\"\n[[gust]]\nH = 9\nU = 5\n"),
            "c.toml: gust[0].duration_s: no duration (give it here or at the top level)"
        );
        assert_eq!(
            err("model = \"m\"\nduration_s = 1\ncontroller = \"pid\"\n[[gust]]\nH = 9\nU = 5\n"),
            "c.toml: controller: 'pid' is not one of: none, example"
        );
        assert_eq!(
            err("model = \"m\"\nduration_s = 1\n[[doublet]]\nsurface = \"a,b\"\namplitude = 0.1\nstart = 0\nwidth = 1\n"),
            "c.toml: doublet[0].surface: 'a,b' contains ','"
        );
    }
}
