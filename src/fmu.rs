//! FMI 2.0 Co-Simulation export of the plant: what `aeroplant fmu` writes and what the FMU
//! binary (`tools/fmu`, crate `aeroplant-fmu`) reads, in one place so that both sides agree on
//! every value reference.
//!
//! Owns: the FMU's setup file (`resources/fmu.json`: step, actuator settings, divergence bound;
//! the settings `aeroplant simulate` would build the plant with), the variable table (inputs,
//! outputs, parameters, in value-reference order), the GUID, and `modelDescription.xml`.
//! The stepping is [`DiscretePlant::step_with_gust`] itself; nothing here steps.
//!
//! # Variables (value reference = position in the table)
//!
//! 1. Inputs: the plant's command vector, one `delta_cmd_<surface>` per surface (absolute
//!    deflection, rad; start = the trim command), in [`DiscretePlant::surfaces`] order; then one
//!    gust velocity per gust axis of the model, `<axis>_m_s` (m/s, start 0), in
//!    [`DiscretePlant::gusts`] order.
//! 2. Outputs: every [`DiscretePlant::outputs_signals`] entry, with its unit. An output depends
//!    on a surface command only where the plant's D matrix has a nonzero entry, and on a gust
//!    input only where [`gust_feedthrough`] has one.
//! 3. Parameters (`fixed`, applied at exitInitializationMode by rebuilding the plant): `dt_s`,
//!    and per surface the actuator dynamics (`bandwidth_rad_s` for the Butterworth third-order
//!    form, `a0`/`a1`/`a2` for an explicit third-order one, `bandwidth_rad_s` = ωn and `zeta` for
//!    the second-order one), `min_rad`, `max_rad`, `rate_rad_s`.
//! 4. Constants (`local`): the trim deflection per surface; with gust inputs, `airspeed_m_s`.
//!
//! New plant outputs appear without changes here: the table is built from the plant's lists.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::artifact::ModelArtifact;
use crate::disturbance::GustAxis;
use crate::plant::{ActuatorDynamics, ActuatorLimits, ActuatorSpec, DiscretePlant, PlantError, PlantOptions};
use crate::statespace::{ContinuousModel, Signal};

/// `modelIdentifier`: the binary is `binaries/linux64/aeroplant.so`.
pub const MODEL_IDENTIFIER: &str = "aeroplant";
/// File names inside the FMU's `resources/`.
pub const MODEL_FILE: &str = "model.json";
pub const SETUP_FILE: &str = "fmu.json";
/// Format name of the setup file.
pub const SETUP_FORMAT: &str = "aeroplant-fmu-setup";
/// A communication step h is accepted when |h − n·dt| ≤ this × h for a whole n ≥ 1.
pub const STEP_RELATIVE_TOLERANCE: f64 = 1e-9;

/// Actuator dynamics as the setup file (and the FMU parameters) name them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "form", rename_all = "snake_case", deny_unknown_fields)]
pub enum DynamicsSetup {
    /// Third-order Butterworth with −3 dB bandwidth `bandwidth_rad_s`.
    Butterworth3 { bandwidth_rad_s: f64 },
    /// Explicit third order a0 / (s³ + a2 s² + a1 s + a0).
    Third { a0: f64, a1: f64, a2: f64 },
    /// Second order ωn² / (s² + 2ζωn s + ωn²), ωn = `bandwidth_rad_s`.
    Second { bandwidth_rad_s: f64, zeta: f64 },
    /// First order 1/(τ s + 1), τ = `lag_s` (the engine's throttle).
    First { lag_s: f64 },
}

/// One surface's actuator in the setup file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSetup {
    pub surface: String,
    pub dynamics: DynamicsSetup,
    pub min_rad: f64,
    pub max_rad: f64,
    pub rate_rad_s: f64,
    pub trim_rad: f64,
}

impl ActuatorSetup {
    /// From a validated spec; a third-order spec that is exactly a Butterworth one is named by
    /// its bandwidth (it is rebuilt bit for bit by [`ActuatorDynamics::third_order_butterworth`]).
    pub fn from_spec(surface: &str, s: &ActuatorSpec) -> Self {
        let dynamics = match s.dynamics {
            ActuatorDynamics::ThirdOrder { a2, .. }
                if ActuatorDynamics::third_order_butterworth(a2 / 2.0) == s.dynamics =>
            {
                DynamicsSetup::Butterworth3 { bandwidth_rad_s: a2 / 2.0 }
            }
            ActuatorDynamics::ThirdOrder { a0, a1, a2 } => DynamicsSetup::Third { a0, a1, a2 },
            ActuatorDynamics::SecondOrder { wn, zeta } => DynamicsSetup::Second { bandwidth_rad_s: wn, zeta },
            ActuatorDynamics::FirstOrder { tau_s } => DynamicsSetup::First { lag_s: tau_s },
        };
        Self {
            surface: surface.to_string(),
            dynamics,
            min_rad: s.limits.min,
            max_rad: s.limits.max,
            rate_rad_s: s.limits.rate,
            trim_rad: s.trim,
        }
    }

    pub fn spec(&self) -> ActuatorSpec {
        let dynamics = match self.dynamics {
            DynamicsSetup::Butterworth3 { bandwidth_rad_s } => {
                ActuatorDynamics::third_order_butterworth(bandwidth_rad_s)
            }
            DynamicsSetup::Third { a0, a1, a2 } => ActuatorDynamics::ThirdOrder { a0, a1, a2 },
            DynamicsSetup::Second { bandwidth_rad_s, zeta } => ActuatorDynamics::second_order(bandwidth_rad_s, zeta),
            DynamicsSetup::First { lag_s } => ActuatorDynamics::FirstOrder { tau_s: lag_s },
        };
        ActuatorSpec {
            dynamics,
            limits: ActuatorLimits { min: self.min_rad, max: self.max_rad, rate: self.rate_rad_s },
            trim: self.trim_rad,
        }
    }
}

/// `resources/fmu.json`: how the FMU builds its plant from `resources/model.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FmuSetup {
    pub format: String,
    /// [`ModelArtifact::model_hash`] of `resources/model.json`.
    pub model_hash: String,
    pub dt_s: f64,
    pub allow_unstable: bool,
    pub max_state_norm: f64,
    /// One per surface, in the model's surface order.
    pub actuators: Vec<ActuatorSetup>,
}

impl FmuSetup {
    /// The setup of an already built plant (the one `aeroplant simulate` would run).
    pub fn from_plant(art: &ModelArtifact, plant: &DiscretePlant) -> Self {
        let o = plant.options();
        Self {
            format: SETUP_FORMAT.into(),
            model_hash: art.model_hash(),
            dt_s: o.dt_s,
            allow_unstable: o.allow_unstable,
            max_state_norm: o.max_state_norm,
            actuators: plant
                .surfaces()
                .iter()
                .zip(plant.actuators())
                .map(|(s, a)| ActuatorSetup::from_spec(s, a))
                .collect(),
        }
    }

    pub fn specs(&self) -> Vec<ActuatorSpec> {
        self.actuators.iter().map(ActuatorSetup::spec).collect()
    }

    pub fn options(&self) -> PlantOptions {
        PlantOptions { dt_s: self.dt_s, allow_unstable: self.allow_unstable, max_state_norm: self.max_state_norm }
    }

    /// Builds the plant (the same [`DiscretePlant::new`] call as `PlantSpec::build_plant`).
    pub fn build_plant(&self, model: &ContinuousModel) -> Result<DiscretePlant, PlantError> {
        if self.actuators.len() != model.surfaces.len()
            || self.actuators.iter().zip(&model.surfaces).any(|(a, s)| a.surface != *s)
        {
            return Err(PlantError::Model(format!(
                "the FMU setup's actuators ({}) are not the model's surfaces ({})",
                self.actuators.iter().map(|a| a.surface.as_str()).collect::<Vec<_>>().join(", "),
                model.surfaces.join(", ")
            )));
        }
        DiscretePlant::new(model, &self.specs(), self.options())
    }

    /// Parses `resources/fmu.json`; the message is one line.
    pub fn from_json(text: &str) -> Result<Self, String> {
        let s: FmuSetup = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if s.format != SETUP_FORMAT {
            return Err(format!("format '{}' is not '{SETUP_FORMAT}'", s.format));
        }
        Ok(s)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("setup serialises") + "\n"
    }

    /// The FMU's GUID: the SHA-256 of the setup (which holds the model hash), first 16 bytes as a UUID.
    pub fn guid(&self) -> String {
        let h = Sha256::digest(self.to_json().as_bytes());
        let x: String = h.iter().take(16).map(|b| format!("{b:02x}")).collect();
        format!("{{{}-{}-{}-{}-{}}}", &x[0..8], &x[8..12], &x[12..16], &x[16..20], &x[20..32])
    }
}

/// One actuator field that is an FMU parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActuatorField {
    Bandwidth,
    Zeta,
    A0,
    A1,
    A2,
    Min,
    Max,
    Rate,
    Lag,
}

impl ActuatorField {
    fn key(self) -> &'static str {
        match self {
            Self::Bandwidth => "bandwidth_rad_s",
            Self::Zeta => "zeta",
            Self::A0 => "a0",
            Self::A1 => "a1",
            Self::A2 => "a2",
            Self::Min => "min_rad",
            Self::Max => "max_rad",
            Self::Rate => "rate_rad_s",
            Self::Lag => "lag_s",
        }
    }

    fn unit(self) -> &'static str {
        match self {
            Self::Bandwidth | Self::Rate => "rad/s",
            Self::Zeta => "1",
            Self::A0 => "1/s3",
            Self::A1 => "1/s2",
            Self::A2 => "1/s",
            Self::Min | Self::Max => "rad",
            Self::Lag => "s",
        }
    }

    fn describe(self, order: &DynamicsSetup) -> &'static str {
        match (self, order) {
            (Self::Bandwidth, DynamicsSetup::Second { .. }) => "actuator natural frequency ωn (second order)",
            (Self::Bandwidth, _) => "actuator -3 dB bandwidth (third-order Butterworth)",
            (Self::Zeta, _) => "actuator damping ratio (second order)",
            (Self::A0, _) => "actuator a0 of a0/(s^3 + a2 s^2 + a1 s + a0)",
            (Self::A1, _) => "actuator a1 of a0/(s^3 + a2 s^2 + a1 s + a0)",
            (Self::A2, _) => "actuator a2 of a0/(s^3 + a2 s^2 + a1 s + a0)",
            (Self::Min, _) => "lower position limit (absolute deflection)",
            (Self::Max, _) => "upper position limit (absolute deflection)",
            (Self::Rate, _) => "rate limit",
            (Self::Lag, _) => "engine time constant (first order)",
        }
    }

    /// The fields of this actuator form, in table order.
    fn of(d: &DynamicsSetup) -> &'static [ActuatorField] {
        use ActuatorField::*;
        match d {
            DynamicsSetup::Butterworth3 { .. } => &[Bandwidth, Min, Max, Rate],
            DynamicsSetup::Third { .. } => &[A0, A1, A2, Min, Max, Rate],
            DynamicsSetup::Second { .. } => &[Bandwidth, Zeta, Min, Max, Rate],
            DynamicsSetup::First { .. } => &[Lag, Min, Max, Rate],
        }
    }
}

/// A parameter of the FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Param {
    /// The plant step, s.
    Dt,
    Actuator {
        surface: usize,
        field: ActuatorField,
    },
}

impl Param {
    /// The value in `setup`.
    pub fn get(self, setup: &FmuSetup) -> f64 {
        match self {
            Param::Dt => setup.dt_s,
            Param::Actuator { surface, field } => {
                let a = &setup.actuators[surface];
                match (field, a.dynamics) {
                    (ActuatorField::Min, _) => a.min_rad,
                    (ActuatorField::Max, _) => a.max_rad,
                    (ActuatorField::Rate, _) => a.rate_rad_s,
                    (ActuatorField::Bandwidth, DynamicsSetup::Butterworth3 { bandwidth_rad_s })
                    | (ActuatorField::Bandwidth, DynamicsSetup::Second { bandwidth_rad_s, .. }) => bandwidth_rad_s,
                    (ActuatorField::Zeta, DynamicsSetup::Second { zeta, .. }) => zeta,
                    (ActuatorField::A0, DynamicsSetup::Third { a0, .. }) => a0,
                    (ActuatorField::A1, DynamicsSetup::Third { a1, .. }) => a1,
                    (ActuatorField::A2, DynamicsSetup::Third { a2, .. }) => a2,
                    (ActuatorField::Lag, DynamicsSetup::First { lag_s }) => lag_s,
                    _ => f64::NAN,
                }
            }
        }
    }

    /// Writes `v` into `setup` (validated when the plant is rebuilt). Allocation-free.
    pub fn set(self, setup: &mut FmuSetup, v: f64) {
        match self {
            Param::Dt => setup.dt_s = v,
            Param::Actuator { surface, field } => {
                let a = &mut setup.actuators[surface];
                match (field, &mut a.dynamics) {
                    (ActuatorField::Min, _) => a.min_rad = v,
                    (ActuatorField::Max, _) => a.max_rad = v,
                    (ActuatorField::Rate, _) => a.rate_rad_s = v,
                    (ActuatorField::Bandwidth, DynamicsSetup::Butterworth3 { bandwidth_rad_s })
                    | (ActuatorField::Bandwidth, DynamicsSetup::Second { bandwidth_rad_s, .. }) => *bandwidth_rad_s = v,
                    (ActuatorField::Zeta, DynamicsSetup::Second { zeta, .. }) => *zeta = v,
                    (ActuatorField::A0, DynamicsSetup::Third { a0, .. }) => *a0 = v,
                    (ActuatorField::A1, DynamicsSetup::Third { a1, .. }) => *a1 = v,
                    (ActuatorField::A2, DynamicsSetup::Third { a2, .. }) => *a2 = v,
                    (ActuatorField::Lag, DynamicsSetup::First { lag_s }) => *lag_s = v,
                    _ => {}
                }
            }
        }
    }
}

/// What a value reference stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarKind {
    /// Command of surface i (index into the plant's command vector).
    Input(usize),
    /// Gust velocity of gust axis k (index into [`DiscretePlant::gusts`]), m/s.
    GustInput(usize),
    /// Plant output i.
    Output(usize),
    Param(Param),
    /// Trim deflection of surface i (constant).
    Trim(usize),
    /// The trim true airspeed (constant; only with gust inputs): gust angle = velocity / it.
    Airspeed,
}

/// One row of the variable table.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub kind: VarKind,
    pub unit: String,
    pub description: String,
    /// Start value (inputs, parameters, constants).
    pub start: Option<f64>,
}

/// The name of surface `s`'s command input.
pub fn input_name(surface: &str) -> String {
    format!("delta_cmd_{surface}")
}

/// The name of gust axis `axis`'s velocity input (`w_gust` → `w_gust_m_s`).
pub fn gust_input_name(axis: &str) -> String {
    format!("{axis}_m_s")
}

fn gust_input_description(axis: &str) -> String {
    let what = match GustAxis::from_name(axis) {
        Some(GustAxis::Vertical) => "vertical gust velocity, positive up (air moving up)",
        Some(GustAxis::Lateral) => "lateral gust velocity, positive to starboard (air moving to starboard)",
        None => "gust velocity",
    };
    format!(
        "{what}, true airspeed units; the gust angle {axis} is this / airspeed_m_s. Set at a communication point, \
         the angle moves there (a jump acts as a step of the angle); within the step its rate is the input's first \
         derivative (fmi2SetRealInputDerivatives, for that step only), else 0"
    )
}

fn output_description(s: &Signal) -> String {
    let rigid = match s.name.as_str() {
        "u" => Some("forward speed perturbation (stability axes)"),
        "w" => Some("normal velocity perturbation (stability axes)"),
        "q" => Some("pitch rate (stability axes)"),
        "theta" => Some("pitch attitude perturbation"),
        "beta" => Some("sideslip angle"),
        "p" => Some("roll rate (stability axes)"),
        "r" => Some("yaw rate (stability axes)"),
        "phi" => Some("bank angle perturbation"),
        _ => None,
    };
    if let Some(r) = rigid {
        return r.to_string();
    }
    let label = s.label.as_deref().map(|l| format!(" (mode {l})")).unwrap_or_default();
    if let Some(m) = s.name.strip_prefix("eta_dot_") {
        format!("modal rate of elastic mode {m}{label}")
    } else if let Some(m) = s.name.strip_prefix("eta_") {
        format!("modal coordinate of elastic mode {m}{label}")
    } else if let Some(c) = s.name.strip_prefix("delta_") {
        format!("actual deflection of surface {c} (absolute, after the actuator)")
    } else {
        format!("plant output {}{label}", s.name)
    }
}

/// The variable table, in value-reference order (see the module docs).
pub fn variables(plant: &DiscretePlant, setup: &FmuSetup) -> Vec<Variable> {
    let mut v = Vec::new();
    // Inputs: the plant's command vector (`step`'s u_cmd), named by its surfaces.
    for (i, s) in plant.surfaces().iter().enumerate() {
        v.push(Variable {
            name: input_name(s),
            kind: VarKind::Input(i),
            unit: "rad".into(),
            description: format!("commanded deflection of surface {s} (absolute; held over each communication step)"),
            start: Some(plant.trim_command()[i]),
        });
    }
    // Gust inputs: one gust velocity per gust axis of the model (after the surfaces, as in the
    // plant's input vector).
    for (k, g) in plant.gusts().iter().enumerate() {
        v.push(Variable {
            name: gust_input_name(g),
            kind: VarKind::GustInput(k),
            unit: "m/s".into(),
            description: gust_input_description(g),
            start: Some(0.0),
        });
    }
    for (i, s) in plant.outputs_signals().iter().enumerate() {
        v.push(Variable {
            name: s.name.clone(),
            kind: VarKind::Output(i),
            unit: s.unit.clone(),
            description: output_description(s),
            start: None,
        });
    }
    v.push(Variable {
        name: "dt_s".into(),
        kind: VarKind::Param(Param::Dt),
        unit: "s".into(),
        description: "plant step (exact zero-order-hold discretisation at this step); every communication step \
                      must be a whole multiple of it"
            .into(),
        start: Some(setup.dt_s),
    });
    for (i, a) in setup.actuators.iter().enumerate() {
        for &field in ActuatorField::of(&a.dynamics) {
            let p = Param::Actuator { surface: i, field };
            v.push(Variable {
                name: format!("actuator_{}_{}", a.surface, field.key()),
                kind: VarKind::Param(p),
                unit: field.unit().into(),
                description: format!("surface {}: {}", a.surface, field.describe(&a.dynamics)),
                start: Some(p.get(setup)),
            });
        }
    }
    for (i, a) in setup.actuators.iter().enumerate() {
        v.push(Variable {
            name: format!("actuator_{}_trim_rad", a.surface),
            kind: VarKind::Trim(i),
            unit: "rad".into(),
            description: format!("surface {}: trim deflection (the command that holds the plant at trim)", a.surface),
            start: Some(a.trim_rad),
        });
    }
    if !plant.gusts().is_empty() {
        v.push(Variable {
            name: "airspeed_m_s".into(),
            kind: VarKind::Airspeed,
            unit: "m/s".into(),
            description: "trim true airspeed of the model: a gust angle is the gust velocity over it".into(),
            start: Some(plant.combined().airspeed_m_s),
        });
    }
    v
}

/// Nonzero entries of the plant's D matrix over the surface commands: (output, input, value).
/// (The D columns of the gust rates act on an input derivative held over a step, never on a
/// value at a communication point: see [`gust_feedthrough`].)
pub fn feedthrough(plant: &DiscretePlant) -> Vec<(usize, usize, f64)> {
    let d = &plant.combined().d;
    let mut out = Vec::new();
    for i in 0..d.nrows() {
        for j in 0..plant.n_inputs().min(d.ncols()) {
            if d[(i, j)] != 0.0 {
                out.push((i, j, d[(i, j)]));
            }
        }
    }
    out
}

/// How the outputs at a communication point follow a gust input set there, per unit change of
/// the gust angle (rad; divide by the airspeed for per m/s): (output, gust axis, ∂y/∂g).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GustFeedthrough {
    /// In step mode a new value is a jump of the angle: the states move by the continuous B
    /// column of the angle's rate times Δg ([`DiscretePlant::jump_gust_angles`]), so
    /// ∂y/∂g = C·b_ġ (which includes the angle state's own column of C).
    pub step: Vec<(usize, usize, f64)>,
    /// Before the first step (instantiated, initialization mode) the value is the initial
    /// angle ([`DiscretePlant::set_gust_angles`]): ∂y/∂g = the angle state's column of C.
    pub init: Vec<(usize, usize, f64)>,
}

/// Index of gust axis k's angle state in the plant's state vector (the gust states come last).
pub fn gust_state_index(plant: &DiscretePlant, k: usize) -> usize {
    plant.n_states() - plant.gusts().len() + k
}

/// The nonzero entries of [`GustFeedthrough`] for `plant`.
pub fn gust_feedthrough(plant: &DiscretePlant) -> GustFeedthrough {
    let sys = plant.combined();
    let (nc, n) = (plant.n_inputs(), plant.n_states());
    let mut f = GustFeedthrough::default();
    for k in 0..plant.gusts().len() {
        let g = gust_state_index(plant, k);
        let b = sys.b.column(nc + k);
        for i in 0..sys.c.nrows() {
            let mut cb = 0.0;
            for j in 0..n {
                cb += sys.c[(i, j)] * b[j];
            }
            if cb != 0.0 {
                f.step.push((i, k, cb));
            }
            if sys.c[(i, g)] != 0.0 {
                f.init.push((i, k, sys.c[(i, g)]));
            }
        }
    }
    f
}

/// SI base-unit exponents of a unit string such as `m/s`, `rad/s`, `1/s2`, `m/s^2`, `kg*m`;
/// None when a factor is not known (the unit is then declared without a base unit).
fn base_unit(unit: &str) -> Option<Vec<(&'static str, i32)>> {
    const BASE: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];
    let mut exps = [0i32; 8];
    let mut add = |factor: &str, sign: i32| -> Option<()> {
        let factor = factor.trim();
        if factor == "1" || factor.is_empty() {
            return Some(());
        }
        let split = factor.find(|c: char| c.is_ascii_digit() || c == '^' || c == '-').unwrap_or(factor.len());
        let (name, pow) = factor.split_at(split);
        let pow: i32 = if pow.is_empty() { 1 } else { pow.trim_start_matches('^').parse().ok()? };
        let derived: &[(&str, i32)] = match name {
            "N" => &[("kg", 1), ("m", 1), ("s", -2)],
            "Pa" => &[("kg", 1), ("m", -1), ("s", -2)],
            "deg" => return None,
            n => {
                let k = BASE.iter().position(|b| *b == n)?;
                exps[k] += sign * pow;
                return Some(());
            }
        };
        for (b, e) in derived {
            let k = BASE.iter().position(|x| x == b)?;
            exps[k] += sign * pow * e;
        }
        Some(())
    };
    let mut parts = unit.split('/');
    for f in parts.next()?.split('*') {
        add(f, 1)?;
    }
    for den in parts {
        for f in den.split('*') {
            add(f, -1)?;
        }
    }
    Some(BASE.iter().zip(exps).filter(|(_, e)| *e != 0).map(|(b, e)| (*b, e)).collect())
}

fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

/// A real as the FMU reads it back bit for bit (Rust's shortest round-trip form).
fn real(v: f64) -> String {
    if v == f64::INFINITY {
        "INF".into()
    } else if v == f64::NEG_INFINITY {
        "-INF".into()
    } else {
        format!("{v:?}")
    }
}

/// `modelDescription.xml` (FMI 2.0, Co-Simulation) for `plant` built with `setup`.
pub fn model_description(art: &ModelArtifact, plant: &DiscretePlant, setup: &FmuSetup) -> String {
    use std::fmt::Write;
    let vars = variables(plant, setup);
    let p = &art.provenance;
    let mut x = String::new();
    // An identifier: importers (OpenModelica's importFMU, Simulink) name generated blocks after it.
    let model_name: String = format!("aeroplant_{}_{}", p.case, art.model.scenario)
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let description = format!(
        "aeroplant plant: case {} ({}), scenario {}, {} states, {} surfaces, {} outputs, dt {} s, model hash {}",
        p.case,
        p.case_hash,
        art.model.scenario,
        plant.n_states(),
        plant.n_inputs(),
        plant.n_outputs(),
        real(setup.dt_s),
        setup.model_hash
    );
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" generationTool="aeroplant {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        xml_escape(&model_name),
        setup.guid(),
        xml_escape(&description),
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#
    );
    let mut units: Vec<&str> = vars.iter().map(|v| v.unit.as_str()).collect();
    units.sort_unstable();
    units.dedup();
    let _ = writeln!(x, "  <UnitDefinitions>");
    for u in units {
        match base_unit(u) {
            Some(b) => {
                let attrs: String = b.iter().map(|(n, e)| format!(r#" {n}="{e}""#)).collect();
                let _ = writeln!(x, r#"    <Unit name="{}"><BaseUnit{attrs}/></Unit>"#, xml_escape(u));
            }
            None => {
                let _ = writeln!(x, r#"    <Unit name="{}"/>"#, xml_escape(u));
            }
        }
    }
    let _ = writeln!(x, "  </UnitDefinitions>");
    let _ = writeln!(x, "  <LogCategories>");
    let _ = writeln!(x, r#"    <Category name="logStatusError" description="errors (always logged)"/>"#);
    let _ = writeln!(x, r#"    <Category name="logStatusWarning" description="warnings (always logged)"/>"#);
    let _ =
        writeln!(x, r#"    <Category name="logAll" description="information: plant built, reset (with loggingOn)"/>"#);
    let _ = writeln!(x, "  </LogCategories>");
    let _ = writeln!(x, r#"  <DefaultExperiment startTime="0" stepSize="{}"/>"#, real(setup.dt_s));
    let _ = writeln!(x, "  <ModelVariables>");
    for (vr, v) in vars.iter().enumerate() {
        let (causality, variability, initial) = match v.kind {
            VarKind::Input(_) | VarKind::GustInput(_) => ("input", "continuous", None),
            VarKind::Output(_) => ("output", "continuous", Some("calculated")),
            VarKind::Param(_) => ("parameter", "fixed", Some("exact")),
            VarKind::Trim(_) | VarKind::Airspeed => ("local", "constant", Some("exact")),
        };
        let initial = initial.map(|i| format!(r#" initial="{i}""#)).unwrap_or_default();
        let start = v.start.map(|s| format!(r#" start="{}""#, real(s))).unwrap_or_default();
        let _ = writeln!(x, "    <!-- {} -->", vr + 1);
        let _ = writeln!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{vr}" description="{}" causality="{causality}" variability="{variability}"{initial}><Real unit="{}"{start}/></ScalarVariable>"#,
            xml_escape(&v.name),
            xml_escape(&v.description),
            xml_escape(&v.unit)
        );
    }
    let _ = writeln!(x, "  </ModelVariables>");
    // Dependencies: output i on input j where D[i, j] ≠ 0 (1-based indices into ModelVariables;
    // the inputs come first, so input j is index j + 1). At initialisation an output with
    // feedthrough also depends on that surface's actuator-dynamics parameters (D scales with
    // them, e.g. ωn² of a second-order actuator). Output i depends on gust input k where the
    // gust feedthrough has an entry: C·b_ġ in step mode, the angle state's column of C at
    // initialisation (see [`GustFeedthrough`]).
    let ft = feedthrough(plant);
    let gft = gust_feedthrough(plant);
    let index_of = |k: VarKind| vars.iter().position(|v| v.kind == k).map(|p| p + 1);
    let deps = |out: usize, init: bool| -> String {
        let mut d: Vec<usize> = Vec::new();
        for &(i, j, _) in &ft {
            if i != out {
                continue;
            }
            d.extend(index_of(VarKind::Input(j)));
            if init {
                let dynamics = &setup.actuators[j].dynamics;
                for &field in ActuatorField::of(dynamics) {
                    if !matches!(field, ActuatorField::Min | ActuatorField::Max | ActuatorField::Rate) {
                        d.extend(index_of(VarKind::Param(Param::Actuator { surface: j, field })));
                    }
                }
            }
        }
        for &(i, k, _) in if init { &gft.init } else { &gft.step } {
            if i == out {
                d.extend(index_of(VarKind::GustInput(k)));
            }
        }
        d.sort_unstable();
        d.dedup();
        d.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(" ")
    };
    let _ = writeln!(x, "  <ModelStructure>");
    let _ = writeln!(x, "    <Outputs>");
    for (k, v) in vars.iter().enumerate() {
        if let VarKind::Output(i) = v.kind {
            let _ = writeln!(x, r#"      <Unknown index="{}" dependencies="{}"/>"#, k + 1, deps(i, false));
        }
    }
    let _ = writeln!(x, "    </Outputs>");
    let _ = writeln!(x, "    <InitialUnknowns>");
    for (k, v) in vars.iter().enumerate() {
        if let VarKind::Output(i) = v.kind {
            let _ = writeln!(x, r#"      <Unknown index="{}" dependencies="{}"/>"#, k + 1, deps(i, true));
        }
    }
    let _ = writeln!(x, "    </InitialUnknowns>");
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base_units() {
        assert_eq!(base_unit("m/s"), Some(vec![("m", 1), ("s", -1)]));
        assert_eq!(base_unit("1/s2"), Some(vec![("s", -2)]));
        assert_eq!(base_unit("m/s^2"), Some(vec![("m", 1), ("s", -2)]));
        assert_eq!(base_unit("1"), Some(vec![]));
        assert_eq!(base_unit("rad/s"), Some(vec![("s", -1), ("rad", 1)]));
        assert_eq!(base_unit("N"), Some(vec![("kg", 1), ("m", 1), ("s", -2)]));
        assert_eq!(base_unit("furlong"), None);
    }

    #[test]
    fn butterworth_setup_round_trips_bit_for_bit() {
        for bw in [20.0, 17.3, 31.7e-3] {
            let spec = ActuatorSpec { dynamics: ActuatorDynamics::third_order_butterworth(bw), ..Default::default() };
            let s = ActuatorSetup::from_spec("e", &spec);
            assert_eq!(s.dynamics, DynamicsSetup::Butterworth3 { bandwidth_rad_s: bw });
            assert_eq!(s.spec(), spec);
        }
        let spec =
            ActuatorSpec { dynamics: ActuatorDynamics::ThirdOrder { a0: 1.0, a1: 3.0, a2: 3.0 }, ..Default::default() };
        assert!(matches!(ActuatorSetup::from_spec("e", &spec).dynamics, DynamicsSetup::Third { .. }));
    }
}
