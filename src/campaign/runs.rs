//! A validated spec expanded into the campaign's runs: an ordered, deterministic list (the
//! spec's tables in file order — turbulence, gust, doublet, input — then each table's
//! parameter combinations, then its controllers), each run with a stable id (`r0000`, ...), its
//! parameters (the table's columns) and the `aeroplant simulate` arguments it stands for; the
//! checks of the runs against the plant; and the campaign's hash (what a results directory
//! belongs to).

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::spec::{CampaignSpec, Controller, GustAmplitude, SetKind};
use super::CampaignError;
use crate::plant::DiscretePlant;

/// The parameter columns of the results table, in order (after `run`).
pub const PARAM_COLUMNS: [&str; 14] = [
    "kind",
    "set",
    "controller",
    "duration_s",
    "seed",
    "axis",
    "H_m",
    "U_m_s",
    "alt_m",
    "t0_s",
    "surface",
    "amplitude_rad",
    "input",
    "condition",
];

/// One run of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Position in the campaign's run list (0-based).
    pub index: usize,
    /// `r0000`, ... (zero-padded to the width of the last index, at least 4 digits).
    pub id: String,
    /// `turbulence`, `gust`, `doublet` or `input`.
    pub kind: &'static str,
    /// The spec table it comes from (`gust[0]`, ...).
    pub set: String,
    pub controller: Controller,
    pub duration_s: f64,
    /// `simulate --turbulence` spec.
    pub turbulence: Option<String>,
    /// `simulate --gust` spec.
    pub gust: Option<String>,
    /// `simulate --doublet` spec.
    pub doublet: Option<String>,
    /// `simulate --input` file.
    pub input: Option<PathBuf>,
    pub seed: Option<u64>,
    pub axis: Option<String>,
    pub h_m: Option<f64>,
    /// Gust peak, m/s TAS (for `U = "cs25"` the design gust the grammar computes).
    pub u_m_s: Option<f64>,
    pub alt_m: Option<f64>,
    pub t0_s: Option<f64>,
    pub surface: Option<String>,
    pub amplitude_rad: Option<f64>,
    /// The flight condition (a spec `conditions` entry) and its index; None: the model's own.
    pub condition: Option<(usize, String)>,
}

fn num(v: f64) -> String {
    format!("{v:?}")
}

impl Run {
    fn new(index: usize, kind: &'static str, set: &str, controller: Controller, duration_s: f64) -> Self {
        Run {
            index,
            id: String::new(),
            kind,
            set: set.to_string(),
            controller,
            duration_s,
            turbulence: None,
            gust: None,
            doublet: None,
            input: None,
            seed: None,
            axis: None,
            h_m: None,
            u_m_s: None,
            alt_m: None,
            t0_s: None,
            surface: None,
            amplitude_rad: None,
            condition: None,
        }
    }

    /// The cells of [`PARAM_COLUMNS`] (empty where a parameter does not apply).
    pub fn param_cells(&self) -> Vec<String> {
        let f = |v: Option<f64>| v.map(num).unwrap_or_default();
        vec![
            self.kind.to_string(),
            self.set.clone(),
            self.controller.as_str().to_string(),
            num(self.duration_s),
            self.seed.map(|s| s.to_string()).unwrap_or_default(),
            self.axis.clone().unwrap_or_default(),
            f(self.h_m),
            f(self.u_m_s),
            f(self.alt_m),
            f(self.t0_s),
            self.surface.clone().unwrap_or_default(),
            f(self.amplitude_rad),
            self.input.as_ref().map(|p| p.display().to_string()).unwrap_or_default(),
            self.condition.as_ref().map(|(_, c)| c.clone()).unwrap_or_default(),
        ]
    }

    /// The arguments of the `aeroplant simulate` invocation this run stands for (without `-o`);
    /// None for a closed-loop run (`simulate` has no controller in the loop).
    pub fn simulate_args(&self, spec: &CampaignSpec) -> Option<Vec<String>> {
        if self.controller != Controller::None {
            return None;
        }
        // At a flight condition the model is the one `assemble --at` writes there.
        let model = match &self.condition {
            None => spec.model.display().to_string(),
            Some((_, c)) => format!("<the model of `aeroplant assemble CASE --at {c}`>"),
        };
        let mut a = vec![model];
        if let Some(c) = &spec.config {
            a.extend(["--config".into(), c.display().to_string()]);
        }
        if let Some(r) = spec.rate_hz {
            a.extend(["--rate".into(), num(r)]);
        }
        if spec.allow_unstable {
            a.push("--allow-unstable".into());
        }
        for (flag, v) in [("--turbulence", &self.turbulence), ("--gust", &self.gust), ("--doublet", &self.doublet)] {
            if let Some(v) = v {
                a.extend([flag.to_string(), v.clone()]);
            }
        }
        if let Some(p) = &self.input {
            a.extend(["--input".into(), p.display().to_string()]);
        }
        a.extend(["--duration".into(), num(self.duration_s)]);
        Some(a)
    }
}

/// The runs of `spec`, in campaign order, with their ids. The gust specs are parsed here (a bad
/// one is an error naming its table), which also gives the CS-25 design gusts' peaks.
pub fn expand(spec: &CampaignSpec) -> Result<Vec<Run>, CampaignError> {
    let file = spec.source.display().to_string();
    let mut runs = Vec::new();
    for set in &spec.sets {
        let mut push = |fill: &dyn Fn(&mut Run)| {
            for &c in &set.controllers {
                let kind = match set.kind {
                    SetKind::Turbulence { .. } => "turbulence",
                    SetKind::Gust { .. } => "gust",
                    SetKind::Doublet { .. } => "doublet",
                    SetKind::Input { .. } => "input",
                };
                let mut r = Run::new(runs.len(), kind, &set.key, c, set.duration_s);
                fill(&mut r);
                runs.push(r);
            }
        };
        match &set.kind {
            SetKind::Turbulence { model, intensity, seeds } => {
                for &s in seeds {
                    push(&|r| {
                        r.turbulence = Some(format!("{model}:{intensity},seed={s}"));
                        r.seed = Some(s);
                    });
                }
            }
            SetKind::Gust { axis, h_m, amplitude, t0_s } => {
                let us: Vec<Option<f64>> = match amplitude {
                    GustAmplitude::Values(v) => v.iter().map(|u| Some(*u)).collect(),
                    GustAmplitude::Cs25 { .. } => vec![None],
                };
                for &h in h_m {
                    for u in &us {
                        let mut g = String::from("1-cos:");
                        if let Some(a) = axis {
                            g.push_str(&format!("axis={a},"));
                        }
                        g.push_str(&format!("H={}", num(h)));
                        match (u, amplitude) {
                            (Some(u), _) => g.push_str(&format!(",U={}", num(*u))),
                            (None, GustAmplitude::Cs25 { alt_m, f_g }) => {
                                g.push_str(&format!(",U=cs25,alt={}", num(*alt_m)));
                                if let Some(f) = f_g {
                                    g.push_str(&format!(",Fg={}", num(*f)));
                                }
                            }
                            (None, GustAmplitude::Values(_)) => unreachable!("values give Some"),
                        }
                        if let Some(t0) = t0_s {
                            g.push_str(&format!(",t0={}", num(*t0)));
                        }
                        let parsed = crate::disturbance::parse_gust_spec(&g).map_err(|e| CampaignError::Spec {
                            file: file.clone(),
                            key: set.key.clone(),
                            message: format!("H = {}: {e}", num(h)),
                        })?;
                        let alt = match amplitude {
                            GustAmplitude::Cs25 { alt_m, .. } => Some(*alt_m),
                            GustAmplitude::Values(_) => None,
                        };
                        push(&|r| {
                            r.gust = Some(g.clone());
                            r.axis = Some(axis.clone().unwrap_or_else(|| "vertical".into()));
                            r.h_m = Some(h);
                            r.u_m_s = Some(parsed.amplitude_m_s());
                            r.alt_m = alt;
                            r.t0_s = Some(parsed.start_s());
                        });
                    }
                }
            }
            SetKind::Doublet { surfaces, amplitudes_rad, start_s, width_s } => {
                for s in surfaces {
                    for &a in amplitudes_rad {
                        push(&|r| {
                            r.doublet = Some(format!("{s},{},{},{}", num(a), num(*start_s), num(*width_s)));
                            r.surface = Some(s.clone());
                            r.amplitude_rad = Some(a);
                            r.t0_s = Some(*start_s);
                        });
                    }
                }
            }
            SetKind::Input { files } => {
                for f in files {
                    push(&|r| r.input = Some(f.clone()));
                }
            }
        }
    }
    // With flight conditions: every run at each condition, condition by condition.
    if !spec.conditions.is_empty() {
        let base = std::mem::take(&mut runs);
        for (ci, c) in spec.conditions.iter().enumerate() {
            for r in &base {
                let mut r = r.clone();
                r.index = runs.len();
                r.condition = Some((ci, c.clone()));
                runs.push(r);
            }
        }
    }
    let n = runs.len();
    for r in &mut runs {
        r.id = run_id(r.index, n);
    }
    Ok(runs)
}

/// The id of run `index` of a campaign of `n` runs: `r` and the index, zero-padded to the
/// width of the last index (at least 4 digits), so ids sort in run order.
pub fn run_id(index: usize, n: usize) -> String {
    let width = n.saturating_sub(1).to_string().len().max(4);
    format!("r{index:0width$}")
}

/// Checks every run against the plant before any is run: turbulence specs at the model's
/// airspeed, doublet surfaces, input files. Errors name the spec file and the run's table.
pub fn check(spec: &CampaignSpec, runs: &[Run], plant: &DiscretePlant) -> Result<(), CampaignError> {
    let bad = |r: &Run, message: String| CampaignError::Spec {
        file: spec.source.display().to_string(),
        key: r.set.clone(),
        message,
    };
    let v = plant.combined().airspeed_m_s;
    for r in runs {
        if let Some(t) = &r.turbulence {
            crate::disturbance::parse_turbulence_spec(t, v).map_err(|e| bad(r, e.to_string()))?;
        }
        if let Some(s) = &r.surface {
            if !plant.surfaces().iter().any(|p| p == s) {
                return Err(bad(
                    r,
                    format!("surface '{s}' is not a plant input (inputs: {})", plant.surfaces().join(", ")),
                ));
            }
        }
        if let Some(p) = &r.input {
            crate::runtime::simulate::InputTable::from_csv_path(p, plant).map_err(|e| bad(r, e.to_string()))?;
        }
    }
    Ok(())
}

fn file_hash(path: &Path) -> Result<String, CampaignError> {
    let bytes = std::fs::read(path).map_err(|e| CampaignError::io(path, e))?;
    Ok(format!("{:x}", Sha256::digest(&bytes)))
}

/// The campaign's identity: SHA-256 over the model artifact's and plant config's bytes, the
/// plant flags, every run (id, controller, duration, `simulate` arguments, input file bytes)
/// and the exceedance levels. Two specs with the same runs on the same files (comments, key
/// order, the output directory and `--shard` aside) have the same hash.
pub fn campaign_hash(spec: &CampaignSpec, runs: &[Run]) -> Result<String, CampaignError> {
    let mut text = String::from("aeroplant campaign 1\n");
    text.push_str(&format!("model {}\n", file_hash(&spec.model)?));
    match &spec.config {
        Some(c) => text.push_str(&format!("config {}\n", file_hash(c)?)),
        None => text.push_str("config builtin\n"),
    }
    text.push_str(&format!("rate {:?} allow_unstable {}\n", spec.rate_hz, spec.allow_unstable));
    for r in runs {
        text.push_str(&format!(
            "{} {} {:?} {:?} {:?} {:?}",
            r.id,
            r.controller.as_str(),
            r.duration_s,
            r.turbulence,
            r.gust,
            r.doublet
        ));
        if let Some(p) = &r.input {
            text.push_str(&format!(" input {}", file_hash(p)?));
        }
        if let Some((_, c)) = &r.condition {
            text.push_str(&format!(" at {c:?}"));
        }
        text.push('\n');
    }
    text.push_str(&format!("exceedance {:?}\n", spec.exceedance));
    Ok(format!("{:x}", Sha256::digest(text.as_bytes())))
}
