//! Validated case data: flight condition, reference values, mass properties, stability and
//! control derivatives, mode and surface lists, and the matrices the case's files hold
//! ([`CaseMatrices`]: structure, sensor shapes, tabulated aerodynamics). Everything here has
//! passed the checks of [`crate::io`]; downstream code may assume finite, positive, consistent
//! values.
//!
//! Units: any consistent system (SI in the bundled cases, ft-slug-s in textbook cases).
//! Angles are radians.

use std::path::PathBuf;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::rfa::GafTable;

/// Trim flight condition (`[flight_condition]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightCondition {
    /// True airspeed V.
    pub v: f64,
    /// Air density ρ.
    pub rho: f64,
    pub mach: f64,
    /// Gravitational acceleration: > 0 in a case with rigid-body modes (derivatives-only
    /// cases included), >= 0 in an elastic-only case, where it enters no equation.
    pub g: f64,
    /// Body x axis above the velocity vector at trim.
    pub alpha0_rad: f64,
    /// Body pitch attitude at trim.
    pub theta0_rad: f64,
    /// Geopotential altitude of the condition, when the case (or the ISA point) states it.
    #[serde(default)]
    pub altitude_m: Option<f64>,
}

impl FlightCondition {
    /// Dynamic pressure q∞ = ½ ρ V².
    pub fn q(&self) -> f64 {
        0.5 * self.rho * self.v * self.v
    }
    /// Flight-path angle γ0 = θ0 − α0: the pitch attitude of the stability axes.
    pub fn gamma0_rad(&self) -> f64 {
        self.theta0_rad - self.alpha0_rad
    }
}

/// Reference values (`[reference]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// Wing area S (required when derivatives are given).
    pub s: Option<f64>,
    /// Reference (mean aerodynamic) chord c.
    pub c_ref: f64,
    /// Semi-chord b used for the reduced frequency k = ω b / V and p = s b / V.
    pub b_semichord: f64,
    /// Wing span (lateral moment reference length, required when derivatives are given).
    pub b_span: Option<f64>,
}

/// Rigid-body mass properties in body axes at the c.g. The inertia tensor is
/// [[Ixx, 0, −Ixz], [0, Iyy, 0], [−Ixz, 0, Izz]] with Ixz = +Σ m x z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MassProps {
    pub m: f64,
    pub ixx: f64,
    pub iyy: f64,
    pub izz: f64,
    pub ixz: f64,
}

/// Nondimensional stability derivatives in stability axes (per radian; rates normalised by
/// c/(2V) for the longitudinal and b_span/(2V) for the lateral coefficients; u by V).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Derivatives {
    pub cl0: f64,
    pub cd0: f64,
    pub cm0: f64,
    pub cl_alpha: f64,
    pub cd_alpha: f64,
    pub cm_alpha: f64,
    pub cl_q: f64,
    pub cm_q: f64,
    pub cd_q: f64,
    pub cl_alphadot: f64,
    pub cm_alphadot: f64,
    pub cl_u: f64,
    pub cd_u: f64,
    pub cm_u: f64,
    pub cy_beta: f64,
    pub cl_beta: f64,
    pub cn_beta: f64,
    pub cy_p: f64,
    pub cl_p: f64,
    pub cn_p: f64,
    pub cy_r: f64,
    pub cl_r: f64,
    pub cn_r: f64,
    pub cy_betadot: f64,
    pub cl_betadot: f64,
    pub cn_betadot: f64,
    /// One entry per control surface, in the manifest's surface order.
    pub controls: Vec<ControlDerivatives>,
    /// Optional derivatives that were absent and therefore taken as zero (`section.key`).
    pub absent_optional: Vec<String>,
}

/// Control derivatives of one surface (per radian of deflection, positive trailing edge down).
/// Rate derivatives are per δ̇ c/(2V) (CL, CD, Cm) and per δ̇ b_span/(2V) (CY, Cl, Cn).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlDerivatives {
    pub surface: String,
    pub cl: f64,
    pub cd: f64,
    pub cm: f64,
    pub cy: f64,
    pub cl_roll: f64,
    pub cn: f64,
    pub cl_dot: f64,
    pub cd_dot: f64,
    pub cm_dot: f64,
    pub cy_dot: f64,
    pub cl_roll_dot: f64,
    pub cn_dot: f64,
}

/// Kind of a generalized coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModeKind {
    Rigid,
    Elastic,
}

/// One structural mode ξ_i.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    pub name: String,
    pub kind: ModeKind,
    pub freq_hz: f64,
    pub generalized_mass: f64,
    pub damping_zeta: Option<f64>,
}

/// The engine (`[thrust]`): a thrust of `throttle · max_n` along `direction_body` through
/// `point_body_m`, reached through a first-order lag. It adds one input channel, named
/// [`THROTTLE_CHANNEL`], after the control surfaces (see [`crate::unified::thrust`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Thrust {
    /// Thrust at full throttle (throttle = 1), N (held constant with speed and altitude).
    pub max_n: f64,
    /// A point of the thrust line, body axes from the c.g. (x forward, y right, z down), m.
    pub point_body_m: [f64; 3],
    /// Unit vector of the thrust, body axes.
    pub direction_body: [f64; 3],
    /// Engine time constant τ of throttle_actual/throttle_cmd = 1/(τ s + 1), s.
    pub lag_s: f64,
    /// A `[[sensors]]` point whose mode shapes carry the thrust into the elastic modes (the
    /// engine mount); without it the thrust acts on the rigid-body modes only.
    pub shape: Option<String>,
}

impl Thrust {
    /// The throttle of steady flight on the flight path of `fc`: the thrust component along the
    /// velocity balances the drag and the weight's component along the path,
    /// `T0 (d · x_s) = q S CD0 + m g sin γ0`, with x_s = (cos α0, 0, sin α0) the velocity
    /// direction in body axes and CD0 the trim drag coefficient. The lift balance is the case's
    /// (its CL0); the thrust's normal component is taken as part of it.
    pub fn trim_throttle(&self, fc: &FlightCondition, s_ref: f64, cd0: f64, mass_kg: f64) -> f64 {
        self.throttle_at(fc.q(), fc.alpha0_rad, fc.gamma0_rad(), fc.g, s_ref, cd0, mass_kg)
    }

    /// [`Self::trim_throttle`] from the scalars of a trim: dynamic pressure `q_pa`, α0, γ0, g.
    #[allow(clippy::too_many_arguments)]
    pub fn throttle_at(
        &self,
        q_pa: f64,
        alpha0_rad: f64,
        gamma0_rad: f64,
        g_m_s2: f64,
        s_ref: f64,
        cd0: f64,
        mass_kg: f64,
    ) -> f64 {
        let along = self.direction_body[0] * alpha0_rad.cos() + self.direction_body[2] * alpha0_rad.sin();
        let needed_n = q_pa * s_ref * cd0 + mass_kg * g_m_s2 * gamma0_rad.sin();
        needed_n / (along * self.max_n)
    }
}

/// Name of the throttle input channel (the protocol's).
pub use aeroplant_proto::outputs::THROTTLE_CHANNEL;

/// Names of the six unit rigid-body modes, in the order the formulation requires.
pub const RIGID_MODE_NAMES: [&str; 6] = ["Tx", "Ty", "Tz", "Rx", "Ry", "Rz"];

/// A validated case.
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    pub dir: PathBuf,
    pub name: String,
    pub flight: FlightCondition,
    pub reference: Reference,
    pub mass: Option<MassProps>,
    pub derivatives: Option<Derivatives>,
    /// Structural modes (rigid first). For a derivatives-only case, the six unit rigid-body
    /// modes generated from the mass properties.
    pub modes: Vec<Mode>,
    /// Control surfaces, in input order.
    pub surfaces: Vec<String>,
    /// True when the manifest had no modes/structure/aero sections.
    pub derivatives_only: bool,
    /// The `[structure]` and `[aero]` sections: where the matrices are (their contents:
    /// [`CaseMatrices`], loaded with the case by [`crate::io::case::load`]).
    pub structure: Option<StructureSpec>,
    pub aero: Option<AeroSpec>,
    /// `[[sensors]]` (their mode shapes: [`Structure::sensors`]).
    pub sensors: Vec<SensorSpec>,
    /// `[thrust]`: the engine, when the case has one.
    pub thrust: Option<Thrust>,
    /// SHA-256 of the case's input files (manifest, derivatives, referenced matrices), hex.
    pub content_hash: String,
}

/// A gust input axis (the disturbance module's, so one name means one thing from the case file
/// to the plant).
pub use crate::disturbance::GustAxis;

impl Case {
    /// True when the first six modes are the unit rigid-body motions Tx, Ty, Tz, Rx, Ry, Rz,
    /// which is what derivative substitution and T_A need.
    pub fn has_unit_rigid_modes(&self) -> bool {
        self.modes.len() >= 6
            && self.modes[..6].iter().zip(RIGID_MODE_NAMES).all(|(m, n)| m.kind == ModeKind::Rigid && m.name == n)
    }

    /// True when the mode selection `mode_idx` starts with the case's six unit rigid modes, in
    /// order: derivative substitution, T_A and the thrust's rigid columns need that.
    pub fn selects_unit_rigid(&self, mode_idx: &[usize]) -> bool {
        self.has_unit_rigid_modes() && mode_idx.len() >= 6 && mode_idx[..6] == [0, 1, 2, 3, 4, 5]
    }

    /// The model's command channels: the control surfaces, then the throttle when the case has
    /// an engine.
    pub fn channels(&self) -> Vec<String> {
        let mut c = self.surfaces.clone();
        if self.thrust.is_some() {
            c.push(THROTTLE_CHANNEL.to_string());
        }
        c
    }
}

// ---------------------------------------------------------------------------------------------
// Validated structure / aero specifications (parsed by `crate::io::case`)
// ---------------------------------------------------------------------------------------------

/// `[structure]`: where the generalized structural matrices live.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StructureSpec {
    pub file: std::path::PathBuf,
    pub matrices: Vec<String>,
    pub n_modes: Option<usize>,
    pub n_rigid: Option<usize>,
    pub n_elastic: Option<usize>,
    pub damping_zeta: Option<f64>,
}

/// One Mach number's tabulated Q(ik) blocks.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AeroMachSet {
    pub label: String,
    pub mach: f64,
    pub k: Vec<f64>,
    pub qhh_names: Vec<String>,
    pub qhc_names: Vec<String>,
    /// Gust-column matrices Q_hG(ik), one per k (empty without `[aero.gust]`).
    pub qhg_names: Vec<String>,
}

/// `[aero]`: tabulated generalized aerodynamic forces.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AeroSpec {
    pub file: std::path::PathBuf,
    pub sign: crate::conventions::AeroSign,
    /// The primary Mach set (the `[aero]` table itself) first, then `[aero.<label>]` sets.
    pub sets: Vec<AeroMachSet>,
    /// `[aero.gust]`: the gust columns, when the case has them.
    pub gust: Option<GustSpec>,
}

/// `[aero.gust]`: generalized forces per unit gust angle, Q_hG(ik) (n_modes × n_axes complex
/// per k, same k list and sign as Q_hh), in `file`; the per-k matrix names of the primary set
/// are `qhg_names`, other Mach sets give their own `qhg_names`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GustSpec {
    pub file: std::path::PathBuf,
    /// Column meaning, in column order.
    pub axes: Vec<GustAxis>,
}

/// `[[sensors]]`: a point of the structure whose motion per modal coordinate is the real 6 ×
/// n_modes matrix `matrix` of `file` (rows ux, uy, uz in m and rx, ry, rz in rad, body axes).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SensorSpec {
    pub name: String,
    pub file: std::path::PathBuf,
    pub matrix: String,
    /// Body axes from the c.g., m (informational: the matrix carries the geometry).
    pub position_body_m: Option<[f64; 3]>,
}

// ---------------------------------------------------------------------------------------------
// The case's matrices (loaded by `crate::io::matrices`)
// ---------------------------------------------------------------------------------------------

/// Generalized structural matrices over the selected modes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Structure {
    #[serde(with = "crate::statespace::rows")]
    pub m: DMatrix<f64>,
    #[serde(with = "crate::statespace::rows")]
    pub c: DMatrix<f64>,
    #[serde(with = "crate::statespace::rows")]
    pub k: DMatrix<f64>,
    /// Inertial coupling to the input channels (n × n_ch): the control surfaces, then zero
    /// columns for the gust axes (a gust moves no mass).
    #[serde(with = "crate::statespace::rows")]
    pub m_c: DMatrix<f64>,
    /// Sensor points: motion per modal coordinate over the same modes.
    pub sensors: Vec<SensorShape>,
}

/// A sensor point's motion per modal coordinate: rows ux, uy, uz (m) and rx, ry, rz (rad), body
/// axes, one column per mode (rigid columns: the exact rigid motion of the point about the c.g.).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorShape {
    pub name: String,
    /// 6 × n.
    #[serde(with = "crate::statespace::rows")]
    pub phs: DMatrix<f64>,
}

/// Tabulated aerodynamics of one Mach number, columns [modes | controls | gust axes], internal
/// sign.
#[derive(Debug, Clone)]
pub struct MachTable {
    pub label: String,
    pub mach: f64,
    pub table: GafTable,
}

/// Structure and aerodynamics of a case over all of its modes.
#[derive(Debug, Clone)]
pub struct CaseMatrices {
    /// M, C, K, M_c over all modes (M_c over the surfaces only) and the sensor shapes.
    pub structure: Structure,
    /// The gust axes whose columns follow the controls in every Mach table.
    pub gusts: Vec<crate::model::GustAxis>,
    /// The primary Mach set first.
    pub aero: Vec<MachTable>,
    pub structure_file: PathBuf,
    pub aero_file: PathBuf,
}
