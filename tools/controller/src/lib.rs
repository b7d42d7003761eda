//! # aeroplant-controller
//!
//! The example flight controller of the aeroplant HIL scenario (the closing demonstration of
//! Baldelli, Chen & Panza 2006): pitch-attitude and roll-attitude hold with pitch-, roll- and
//! yaw-rate inner loops, designed on the quasi-steady rigid-body model and flown against the
//! plant daemon (or offline against the same discrete plant).
//!
//! * [`Gains`]: the design, read from `tools/controller/gains.toml` (written by the
//!   `design_gains` tool, feature `design`).
//! * [`ControlLaw`]: the pure, allocation-free control law, discrete at the plant rate:
//!   `step(&values, &references, dt) -> deflections`.
//! * [`Doublet`]: the pitch-command doublet.
//! * [`client::fly`]: the flight loop over the daemon (zenoh or iceoryx2, lockstep or
//!   free-running), on `aeroplant-proto`'s client.
//! * `offline` (feature `design`): the same loop against the same discrete plant, in
//!   process, without transports.
//! * [`Trajectory`]: the recorded closed-loop time histories (CSV), shared by the client, the
//!   offline simulation and the report.
//!
//! The law itself ([`Gains`], [`ControlLaw`], [`References`], [`SurfaceSpec`], ...) lives in the
//! crate `aeroplant-law` (`law/`), re-exported here; its crate docs give the control law.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};

pub mod client;
#[cfg(feature = "design")]
pub mod design;
#[cfg(feature = "design")]
pub mod offline;
#[cfg(feature = "design")]
pub mod report;

pub use aeroplant_law::{
    law_surfaces, ControlLaw, DesignInfo, Doublet, Gains, HeadingIntegrator, Kinematics, Mixer, PlaneGains, References,
    ScenarioSpec, SurfaceSpec, LAT_STATES, LON_STATES, VIRTUAL_INPUTS,
};

/// A recorded closed-loop run: per step k, the plant's values at step k (state k), the
/// reference and the command computed from them (applied over [t_k, t_k+1)).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub output_names: Vec<String>,
    pub surfaces: Vec<String>,
    pub dt_ns: u64,
    pub step_index: Vec<u64>,
    pub theta_ref: Vec<f64>,
    pub values: Vec<Vec<f64>>,
    pub commands: Vec<Vec<f64>>,
}

impl Trajectory {
    pub fn new(output_names: Vec<String>, surfaces: Vec<String>, dt_ns: u64) -> Self {
        Self {
            output_names,
            surfaces,
            dt_ns,
            step_index: Vec::new(),
            theta_ref: Vec::new(),
            values: Vec::new(),
            commands: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.step_index.len()
    }

    pub fn is_empty(&self) -> bool {
        self.step_index.is_empty()
    }

    pub fn push(&mut self, step: u64, theta_ref: f64, values: &[f64], cmd: &[f64]) {
        self.step_index.push(step);
        self.theta_ref.push(theta_ref);
        self.values.push(values.to_vec());
        self.commands.push(cmd.to_vec());
    }

    /// Time of row i, s.
    pub fn time_s(&self, i: usize) -> f64 {
        (self.step_index[i] * self.dt_ns) as f64 * 1e-9
    }

    /// Column of an output by name.
    pub fn output(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.output_names.iter().position(|n| n == name)?;
        Some(self.values.iter().map(|v| v[j]).collect())
    }

    /// CSV: `step,t_s,theta_ref,<outputs...>,cmd:<surface>...`; floats in Rust's shortest
    /// round-trip form, so a file read back is bit-identical.
    pub fn to_csv(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!("# dt_ns={}\n", self.dt_ns));
        s.push_str("step,t_s,theta_ref");
        for n in &self.output_names {
            s.push(',');
            s.push_str(n);
        }
        for n in &self.surfaces {
            s.push_str(",cmd:");
            s.push_str(n);
        }
        s.push('\n');
        for i in 0..self.len() {
            s.push_str(&format!("{},{:?},{:?}", self.step_index[i], self.time_s(i), self.theta_ref[i]));
            for v in self.values[i].iter().chain(&self.commands[i]) {
                s.push_str(&format!(",{v:?}"));
            }
            s.push('\n');
        }
        s
    }

    pub fn from_csv(text: &str) -> Result<Self> {
        let mut lines = text.lines();
        let first = lines.next().ok_or_else(|| anyhow!("empty trajectory CSV"))?;
        let dt_ns: u64 = first
            .strip_prefix("# dt_ns=")
            .ok_or_else(|| anyhow!("trajectory CSV: first line must be '# dt_ns=<n>'"))?
            .trim()
            .parse()?;
        let header: Vec<&str> = lines.next().ok_or_else(|| anyhow!("trajectory CSV: no header"))?.split(',').collect();
        if header.len() < 3 || header[..3] != ["step", "t_s", "theta_ref"] {
            bail!("trajectory CSV: header must start with step,t_s,theta_ref");
        }
        let mut outputs = Vec::new();
        let mut surfaces = Vec::new();
        for h in &header[3..] {
            match h.strip_prefix("cmd:") {
                Some(s) => surfaces.push(s.to_string()),
                None if surfaces.is_empty() => outputs.push(h.to_string()),
                None => bail!("trajectory CSV: output column '{h}' after the command columns"),
            }
        }
        let mut t = Trajectory::new(outputs, surfaces, dt_ns);
        let (no, ns) = (t.output_names.len(), t.surfaces.len());
        for (ln, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 3 + no + ns {
                bail!("trajectory CSV line {}: {} fields, header has {}", ln + 3, f.len(), 3 + no + ns);
            }
            let num = |s: &str| s.parse::<f64>().with_context(|| format!("line {}: '{s}'", ln + 3));
            let step: u64 = f[0].parse()?;
            let vals = f[3..3 + no].iter().map(|s| num(s)).collect::<Result<Vec<_>>>()?;
            let cmd = f[3 + no..].iter().map(|s| num(s)).collect::<Result<Vec<_>>>()?;
            t.push(step, num(f[2])?, &vals, &cmd);
        }
        Ok(t)
    }

    pub fn write_csv(&self, path: &Path) -> Result<()> {
        if let Some(d) = path.parent() {
            if !d.as_os_str().is_empty() {
                std::fs::create_dir_all(d)?;
            }
        }
        std::fs::write(path, self.to_csv()).with_context(|| format!("{}: cannot write", path.display()))
    }

    pub fn read_csv(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
        Self::from_csv(&text).with_context(|| path.display().to_string())
    }

    /// Largest |a − b| over all values and commands, with the step count compared first.
    /// `Ok(0.0)` means bit-identical up to signed zeros.
    pub fn max_abs_diff(&self, other: &Trajectory) -> Result<f64> {
        if self.len() != other.len() {
            bail!("trajectories have {} and {} rows", self.len(), other.len());
        }
        if self.output_names != other.output_names || self.surfaces != other.surfaces {
            bail!("trajectories have different columns");
        }
        let mut m = 0.0f64;
        for i in 0..self.len() {
            if self.step_index[i] != other.step_index[i] {
                bail!("row {i}: step {} vs {}", self.step_index[i], other.step_index[i]);
            }
            for (a, b) in
                self.values[i].iter().chain(&self.commands[i]).zip(other.values[i].iter().chain(&other.commands[i]))
            {
                let d = (a - b).abs();
                m = m.max(if d.is_nan() { f64::INFINITY } else { d });
            }
        }
        Ok(m)
    }

    /// Number of rows whose values or commands differ in any bit.
    pub fn bitwise_mismatches(&self, other: &Trajectory) -> usize {
        (0..self.len().min(other.len()))
            .filter(|&i| {
                let a = self.values[i].iter().chain(&self.commands[i]);
                let b = other.values[i].iter().chain(&other.commands[i]);
                a.zip(b).any(|(x, y)| x.to_bits() != y.to_bits())
            })
            .count()
            + self.len().abs_diff(other.len())
    }
}
