//! # aeroplant-law
//!
//! The pure part of the example flight controller (`aeroplant-controller`): the gains file
//! ([`Gains`], `tools/controller/gains.toml`) and the allocation-free [`ControlLaw`]. Its own
//! crate with no aeroplant dependency, so that both the controller and the `aeroplant` library
//! (closed-loop campaigns, `aeroplant campaign`) use the one law without a package cycle (the
//! controller's `design` feature depends on the `aeroplant` library).
//!
//! # Control law
//!
//! With the stability-axis perturbations x_lon = (u, w, q, θ), x_lat = (β, p, r, φ) read by
//! name from the plant outputs and the references θ_ref, φ_ref:
//!
//! ```text
//! v_q        = N_u,lon θ_ref − K_lon (x_lon − N_x,lon θ_ref)              (pitch "acceleration" demand)
//! [v_p, v_r] = N_u,lat φ_ref − K_lat (x_lat − N_x,lat φ_ref)              (roll / yaw demands)
//! δ_cmd      = δ_trim + M [v_q, v_p, v_r]ᵀ,  clamped to the surface position limits
//! ```
//!
//! M (4 × 3) is the mixer: the pseudo-inverse of the control effectiveness of the four surfaces
//! onto (q̇, ṗ, ṙ), so v is an angular-acceleration demand in rad/s² and each demand leaves the
//! other two axes' accelerations untouched (on the design model). The gains on q, p and r are
//! the rate inner loops, those on θ and φ the attitude loops; the (u, w) and β terms are the
//! remaining full-state LQR terms. (N_x, N_u) put the design model's equilibrium at the
//! reference (Franklin–Powell reference input; longitudinally the short-term equilibrium at
//! frozen speed, see `design`).
//!
//! The law is static (no controller states), so its discrete form at the plant rate is exact
//! sampling: the command for step k is computed from the state published for step k and held
//! by the plant over [t_k, t_k+1). `dt` is used only by the optional heading integrator.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};

/// Names of the longitudinal design states, in order.
pub const LON_STATES: [&str; 4] = ["u", "w", "q", "theta"];
/// Names of the lateral design states, in order.
pub const LAT_STATES: [&str; 4] = ["beta", "p", "r", "phi"];
/// The virtual (mixer) inputs, in order.
pub const VIRTUAL_INPUTS: [&str; 3] = ["q_dot", "p_dot", "r_dot"];

/// Where the design came from (informational; checked against the plant's surfaces).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignInfo {
    pub case: String,
    pub scenario: String,
    pub method: String,
    /// Surfaces in mixer-row order.
    pub surfaces: Vec<String>,
    /// Plant rate the discrete checks were made at.
    pub rate_hz: f64,
}

/// δ = M v: 4 rows (surfaces), 3 columns (q̇, ṗ, ṙ demands).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mixer {
    /// Row i: the deflection of surface i per unit (q̇, ṗ, ṙ) demand, rad per rad/s².
    pub matrix: Vec<[f64; 3]>,
}

/// One plane's full-state feedback and reference input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneGains {
    /// Row j: the gains of virtual input j on the 4 states (1 row longitudinal: q̇;
    /// 2 rows lateral: ṗ, ṙ).
    pub k: Vec<[f64; 4]>,
    /// Equilibrium state per unit reference (θ_ref or φ_ref).
    pub n_x: [f64; 4],
    /// Equilibrium virtual input per unit reference, one per row of `k`.
    pub n_u: Vec<f64>,
}

/// Heading kinematics for the report: ψ̇ = psi_dot_r · r + psi_dot_p · p (the ψ row of the
/// stability-axis model, linearised).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kinematics {
    pub psi_dot_r: f64,
    pub psi_dot_p: f64,
}

/// The pitch-command doublet: θ_ref = +A on [start, start + width), −A on
/// [start + width, start + 2 width), 0 otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Doublet {
    pub amplitude_rad: f64,
    pub start_s: f64,
    pub width_s: f64,
}

impl Doublet {
    /// Reference at time t.
    pub fn value_at(&self, t: f64) -> f64 {
        let s = t - self.start_s;
        if s < 0.0 || s >= 2.0 * self.width_s {
            0.0
        } else if s < self.width_s {
            self.amplitude_rad
        } else {
            -self.amplitude_rad
        }
    }

    /// Reference for step k at step length `dt_ns` (exact integer time, as the plant's
    /// `sim_time_ns`), so client and offline simulation switch at the same step.
    pub fn value_at_step(&self, k: u64, dt_ns: u64) -> f64 {
        self.value_at((k * dt_ns) as f64 * 1e-9)
    }
}

/// The scenario the gains file proposes (the client's defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    pub doublet: Doublet,
    pub duration_s: f64,
    pub rate_hz: f64,
}

/// The contents of `gains.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub design: DesignInfo,
    pub mixer: Mixer,
    pub longitudinal: PlaneGains,
    pub lateral: PlaneGains,
    pub kinematics: Kinematics,
    pub scenario: ScenarioSpec,
}

impl Gains {
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let g: Gains = toml::from_str(text).context("gains: not a valid gains file")?;
        g.validate()?;
        Ok(g)
    }

    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
        Self::from_toml_str(&text).with_context(|| path.display().to_string())
    }

    /// The committed gains (`tools/controller/gains.toml`), embedded at compile time.
    pub fn bundled() -> Self {
        Self::from_toml_str(include_str!("../../gains.toml")).expect("bundled gains.toml is valid")
    }

    pub fn validate(&self) -> Result<()> {
        for (p, what, n) in [(&self.longitudinal, "longitudinal", 1), (&self.lateral, "lateral", 2)] {
            if p.k.len() != n || p.n_u.len() != n {
                bail!("{what}: expected {n} gain row(s) and n_u entries, got {} and {}", p.k.len(), p.n_u.len());
            }
        }
        if self.mixer.matrix.len() != self.design.surfaces.len() {
            bail!(
                "mixer has {} rows for {} surfaces ({})",
                self.mixer.matrix.len(),
                self.design.surfaces.len(),
                self.design.surfaces.join(", ")
            );
        }
        let all = self
            .mixer
            .matrix
            .iter()
            .flatten()
            .chain(self.longitudinal.k.iter().flatten())
            .chain(&self.longitudinal.n_x)
            .chain(&self.longitudinal.n_u)
            .chain(self.lateral.k.iter().flatten())
            .chain(&self.lateral.n_x)
            .chain(&self.lateral.n_u);
        if all.into_iter().any(|v| !v.is_finite()) {
            bail!("non-finite gain");
        }
        Ok(())
    }

    pub fn to_toml_string(&self) -> Result<String> {
        Ok(toml::to_string(self)?)
    }
}

/// Attitude references (perturbations from trim, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct References {
    pub theta_rad: f64,
    pub phi_rad: f64,
}

/// The channels the law flies: the plant's surfaces without the engine's throttle (which it
/// holds at the trim throttle: the law has no speed loop).
pub fn law_surfaces(channels: &[String]) -> Vec<String> {
    channels.iter().filter(|c| c.as_str() != aeroplant_proto::outputs::THROTTLE_CHANNEL).cloned().collect()
}

/// One surface as the plant describes it (name, position limits, trim deflection).
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceSpec {
    pub name: String,
    pub min_rad: f64,
    pub max_rad: f64,
    pub trim_rad: f64,
}

/// The control law, bound to a plant's output and surface layout. Allocation-free `step`.
#[derive(Debug, Clone)]
pub struct ControlLaw {
    gains: Gains,
    /// Output index of u, w, q, θ, β, p, r, φ in the plant's value vector.
    idx: [usize; 8],
    /// For each plant channel: the mixer row it takes (`None`: the throttle, held at trim).
    rows: Vec<Option<usize>>,
    surfaces: Vec<SurfaceSpec>,
    /// Last (clamped) command and whether a clamp was active.
    saturated: bool,
}

impl ControlLaw {
    /// Binds `gains` to a plant with outputs `output_names` (in value order) and `surfaces`
    /// (in command order). Every design state must be an output and every design surface a
    /// plant surface (and vice versa).
    pub fn new(gains: Gains, output_names: &[&str], surfaces: &[SurfaceSpec]) -> Result<Self> {
        gains.validate()?;
        let mut idx = [0usize; 8];
        for (slot, name) in idx.iter_mut().zip(LON_STATES.iter().chain(LAT_STATES.iter())) {
            *slot = output_names
                .iter()
                .position(|o| o == name)
                .ok_or_else(|| anyhow!("plant has no output '{name}' (outputs: {})", output_names.join(", ")))?;
        }
        let names: Vec<String> = surfaces.iter().map(|s| s.name.clone()).collect();
        let flown = law_surfaces(&names);
        if flown.len() != gains.design.surfaces.len() {
            bail!(
                "plant has {} surfaces ({}), the gains were designed for {} ({})",
                flown.len(),
                flown.join(", "),
                gains.design.surfaces.len(),
                gains.design.surfaces.join(", ")
            );
        }
        let mut rows = Vec::with_capacity(surfaces.len());
        for s in surfaces {
            let r = if s.name == aeroplant_proto::outputs::THROTTLE_CHANNEL {
                None
            } else {
                Some(
                    gains
                        .design
                        .surfaces
                        .iter()
                        .position(|d| *d == s.name)
                        .ok_or_else(|| anyhow!("plant surface '{}' is not in the design", s.name))?,
                )
            };
            if !(s.min_rad <= s.trim_rad && s.trim_rad <= s.max_rad) {
                bail!("surface '{}': trim {} outside [{}, {}]", s.name, s.trim_rad, s.min_rad, s.max_rad);
            }
            rows.push(r);
        }
        Ok(Self { gains, idx, rows, surfaces: surfaces.to_vec(), saturated: false })
    }

    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    pub fn n_surfaces(&self) -> usize {
        self.rows.len()
    }

    /// True when the last command was clamped to a position limit.
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// The virtual demands v = (q̇, ṗ, ṙ) for the plant values and references.
    pub fn virtual_demands(&self, values: &[f64], r: &References) -> [f64; 3] {
        let x = |i: usize| values[self.idx[i]];
        let lon = &self.gains.longitudinal;
        let lat = &self.gains.lateral;
        let mut v = [0.0; 3];
        let mut acc = lon.n_u[0] * r.theta_rad;
        for j in 0..4 {
            acc -= lon.k[0][j] * (x(j) - lon.n_x[j] * r.theta_rad);
        }
        v[0] = acc;
        for (row, slot) in v[1..].iter_mut().enumerate() {
            let mut acc = lat.n_u[row] * r.phi_rad;
            for j in 0..4 {
                acc -= lat.k[row][j] * (x(4 + j) - lat.n_x[j] * r.phi_rad);
            }
            *slot = acc;
        }
        v
    }

    /// One controller step: absolute surface commands (rad, plant surface order) from the plant
    /// values (in `output_names` order) and the references. `dt` is not needed by this static
    /// law (kept for the interface; the heading integrator is [`HeadingIntegrator`]).
    pub fn step(&mut self, values: &[f64], r: &References, _dt: f64, out: &mut [f64]) {
        assert_eq!(out.len(), self.rows.len(), "command buffer length");
        let v = self.virtual_demands(values, r);
        let mut sat = false;
        for ((o, &row), s) in out.iter_mut().zip(&self.rows).zip(&self.surfaces) {
            let Some(row) = row else {
                *o = s.trim_rad;
                continue;
            };
            let m = &self.gains.mixer.matrix[row];
            let d = s.trim_rad + (m[0] * v[0] + m[1] * v[1] + m[2] * v[2]);
            let c = d.clamp(s.min_rad, s.max_rad);
            sat |= c != d;
            *o = c;
        }
        self.saturated = sat;
    }
}

/// ψ from the yaw and roll rates (trapezoidal rule over the samples), for plants that do not
/// output heading.
#[derive(Debug, Clone, Copy)]
pub struct HeadingIntegrator {
    k: Kinematics,
    psi: f64,
    last: Option<f64>,
}

impl HeadingIntegrator {
    pub fn new(k: Kinematics) -> Self {
        Self { k, psi: 0.0, last: None }
    }

    /// Adds the sample (p, r) taken `dt` after the previous one; returns ψ.
    pub fn update(&mut self, p: f64, r: f64, dt: f64) -> f64 {
        let rate = self.k.psi_dot_r * r + self.k.psi_dot_p * p;
        if let Some(l) = self.last {
            self.psi += 0.5 * dt * (l + rate);
        }
        self.last = Some(rate);
        self.psi
    }
}
