//! A model family: what the model of one case needs to be assembled again at any condition of
//! its envelope, without the case directory and without a refit.
//!
//! At a fixed Mach the fitted RFA coefficients depend on k only, so the assembled equations
//! are explicit in q and V (aerodynamic stiffness q A0, damping q (b/V) A1, mass q (b/V)² A2,
//! lag rows scaled by V/b; Eqs. 6/25). With derivatives substituted, the rigid rows also need
//! the trim at the condition ([`crate::unified::trim`]). A family therefore holds the fitted matrices
//! before derivative substitution (one set per Mach table, all on the same lag roots), the
//! structure, the mode selection, the case's reference data and derivatives, and the trim law;
//! [`ModelFamily::at`] runs the same [`finish_parts`] the case's own assembly runs. At the
//! case's condition the result is the case's model bit for bit.
//!
//! Mach: with several tables the coefficients are interpolated linearly in Mach between the two
//! that bracket it (A0, A1, A2, D and E on the same lag roots; one of D and E is shared, so the
//! interpolated Q(p) is the interpolation of the tables' fitted Q(p)), and a Mach outside the
//! tables is refused. A single table is used at every Mach; leaving [`MACH_BAND`] around it
//! gives a warning.

use serde::{Deserialize, Serialize};

use super::point::Condition;
use super::EnvelopeError;
use crate::model::{Case, Derivatives, FlightCondition, MassProps, Mode, Reference};
use crate::unified::aeroelastic::{finish_parts, Parts};
use crate::unified::trim::{Trim, TrimLaw};
use crate::unified::{AeroMatrices, Assembled, Scenario, Structure};

/// Half-width of the Mach band around a single table inside which it is used without warning.
/// Prandtl–Glauert's 1/√(1 − M²) changes by under 1 % from Mach 0.15 to 0.2.
pub const MACH_BAND: f64 = 0.05;

/// What assembly needs of a case (its files aside).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseCore {
    pub name: String,
    pub flight: FlightCondition,
    pub reference: Reference,
    pub mass: Option<MassProps>,
    pub derivatives: Option<Derivatives>,
    pub modes: Vec<Mode>,
    pub surfaces: Vec<String>,
    /// The engine (`[thrust]`), when the case has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust: Option<crate::model::Thrust>,
    pub content_hash: String,
}

impl CaseCore {
    pub fn of(case: &Case) -> Self {
        CaseCore {
            name: case.name.clone(),
            flight: case.flight.clone(),
            reference: case.reference.clone(),
            mass: case.mass.clone(),
            derivatives: case.derivatives.clone(),
            modes: case.modes.clone(),
            surfaces: case.surfaces.clone(),
            thrust: case.thrust.clone(),
            content_hash: case.content_hash.clone(),
        }
    }

    pub fn to_case(&self) -> Case {
        Case {
            dir: Default::default(),
            name: self.name.clone(),
            flight: self.flight.clone(),
            reference: self.reference.clone(),
            mass: self.mass.clone(),
            derivatives: self.derivatives.clone(),
            modes: self.modes.clone(),
            surfaces: self.surfaces.clone(),
            derivatives_only: false,
            structure: None,
            aero: None,
            sensors: Vec::new(),
            thrust: self.thrust.clone(),
            content_hash: self.content_hash.clone(),
        }
    }
}

/// The fitted aerodynamics of one Mach table (before derivative substitution).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MachAero {
    pub label: String,
    pub mach: f64,
    pub aero: AeroMatrices,
}

/// See the module doc.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFamily {
    pub case: CaseCore,
    pub scenario: Scenario,
    pub mode_idx: Vec<usize>,
    pub structure: Structure,
    /// Increasing Mach.
    pub aero: Vec<MachAero>,
    pub enforce_invariance: bool,
    pub trim: TrimLaw,
    /// The speeds the fit and its gate cover, m/s: below the lowest the fit's range may not
    /// reach the model's frequencies (a warning, see [`ModelFamily::at`]).
    pub v_fit_min_m_s: f64,
    pub v_fit_max_m_s: f64,
}

/// The model of a family at one condition.
#[derive(Debug, Clone)]
pub struct AtPoint {
    pub condition: Condition,
    pub trim: Trim,
    /// The flight condition assembled at (trim included).
    pub flight: FlightCondition,
    /// The Mach table(s) in use, e.g. `aero (Mach 0.15)` or `aero.mach_0 + aero (Mach 0 to 0.2,
    /// weight 0.5)`.
    pub mach_tables: String,
    pub assembled: Assembled,
    /// The aerodynamics after derivative substitution.
    pub aero: AeroMatrices,
    pub invariance_max_correction: Option<f64>,
    /// Warnings about this point (Mach band, below the fit's speed range).
    pub warnings: Vec<String>,
}

fn lerp(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>, w: f64) -> nalgebra::DMatrix<f64> {
    a.zip_map(b, |x, y| x + w * (y - x))
}

impl ModelFamily {
    /// The family of a model fitted for `case`, with `aero` one entry per Mach table.
    pub fn new(
        case: &Case,
        parts: Parts<'_>,
        mut aero: Vec<MachAero>,
        v_fit_min_m_s: f64,
        v_fit_max_m_s: f64,
    ) -> Result<Self, EnvelopeError> {
        if aero.is_empty() {
            return Err(EnvelopeError::Mach("a model family needs at least one Mach table".into()));
        }
        aero.sort_by(|a, b| a.mach.total_cmp(&b.mach));
        // Q is linear in the interpolated coefficients when the tables share their lag roots
        // and either D (minimum-state on held lags) or E (Roger: stacked identities).
        let first = &aero[0].aero;
        for m in &aero[1..] {
            let a = &m.aero;
            let shared = a.r == first.r
                && a.a0.shape() == first.a0.shape()
                && a.d.shape() == first.d.shape()
                && (a.d == first.d || (a.e_s == first.e_s && a.e_c == first.e_c));
            if !shared {
                return Err(EnvelopeError::Mach(format!(
                    "Mach table {} (Mach {}) does not share the lag states of {} (R, and D or E, must be equal)",
                    m.label, m.mach, aero[0].label
                )));
            }
        }
        Ok(ModelFamily {
            case: CaseCore::of(case),
            scenario: parts.scenario,
            mode_idx: parts.mode_idx.to_vec(),
            structure: parts.structure.clone(),
            aero,
            enforce_invariance: parts.enforce_invariance,
            trim: TrimLaw::new(case),
            v_fit_min_m_s,
            v_fit_max_m_s,
        })
    }

    /// The aerodynamics at `mach` and the tables used.
    pub fn aero_at(&self, mach: f64) -> Result<(AeroMatrices, String, Option<String>), EnvelopeError> {
        if !mach.is_finite() || mach < 0.0 {
            return Err(EnvelopeError::Field { field: "mach", message: format!("{mach} is not finite and >= 0") });
        }
        if mach >= 1.0 {
            return Err(EnvelopeError::Mach(format!("Mach {mach} is not subsonic; the tables are subsonic")));
        }
        if self.aero.len() == 1 {
            let t = &self.aero[0];
            // One text per table, so a plant moving through many conditions warns once.
            let warn = ((mach - t.mach).abs() > MACH_BAND).then(|| {
                format!(
                    "the Mach number has left the band of {MACH_BAND} around the case's only table ({} at Mach {}); its aerodynamics are used unchanged",
                    t.label, t.mach
                )
            });
            return Ok((t.aero.clone(), format!("{} (Mach {})", t.label, t.mach), warn));
        }
        let (lo, hi) = (&self.aero[0], &self.aero[self.aero.len() - 1]);
        let tol = 1e-9;
        if mach < lo.mach - tol || mach > hi.mach + tol {
            return Err(EnvelopeError::Mach(format!(
                "Mach {mach} is outside the tabulated Mach range {} to {} (no extrapolation)",
                lo.mach, hi.mach
            )));
        }
        if let Some(t) = self.aero.iter().find(|t| t.mach == mach) {
            return Ok((t.aero.clone(), format!("{} (Mach {})", t.label, t.mach), None));
        }
        let i = self.aero.windows(2).position(|w| mach <= w[1].mach).unwrap_or(self.aero.len() - 2);
        let (a, b) = (&self.aero[i], &self.aero[i + 1]);
        let w = ((mach - a.mach) / (b.mach - a.mach)).clamp(0.0, 1.0);
        let (x, y) = (&a.aero, &b.aero);
        let m = AeroMatrices {
            gusts: x.gusts.clone(),
            a0: lerp(&x.a0, &y.a0, w),
            a1: lerp(&x.a1, &y.a1, w),
            a2: lerp(&x.a2, &y.a2, w),
            a0c: lerp(&x.a0c, &y.a0c, w),
            a1c: lerp(&x.a1c, &y.a1c, w),
            a2c: lerp(&x.a2c, &y.a2c, w),
            d: lerp(&x.d, &y.d, w),
            r: x.r.clone(),
            e_s: lerp(&x.e_s, &y.e_s, w),
            e_c: lerp(&x.e_c, &y.e_c, w),
        };
        Ok((m, format!("{} + {} (Mach {} to {}, weight {w:.4})", a.label, b.label, a.mach, b.mach), None))
    }

    /// The flight condition (trim included) of `c`.
    pub fn flight_condition(&self, c: &Condition, trim: &Trim) -> FlightCondition {
        FlightCondition {
            v: c.v_m_s,
            rho: c.rho_kg_m3,
            mach: c.mach,
            g: self.case.flight.g,
            alpha0_rad: trim.alpha0_rad,
            theta0_rad: trim.theta0_rad,
            altitude_m: c.altitude_m,
        }
    }

    /// The model at condition `c` (see the module doc).
    pub fn at(&self, c: &Condition) -> Result<AtPoint, EnvelopeError> {
        let (aero_fit, mach_tables, mach_warn) = self.aero_at(c.mach)?;
        let trim = self.trim.at(c.q_pa);
        let flight = self.flight_condition(c, &trim);
        let d = trim.derivatives(self.case.derivatives.as_ref());
        let case = self.case.to_case();
        let parts = Parts {
            scenario: self.scenario,
            mode_idx: &self.mode_idx,
            structure: &self.structure,
            aero_fit: &aero_fit,
            enforce_invariance: self.enforce_invariance,
        };
        let crate::unified::aeroelastic::Finished { assembled, aero, invariance, .. } =
            finish_parts(&case, parts, &flight, d.as_ref()).map_err(|e| EnvelopeError::Assembly(e.to_string()))?;
        let mut warnings: Vec<String> = mach_warn.into_iter().collect();
        if c.v_m_s < self.v_fit_min_m_s * (1.0 - 1e-12) {
            warnings.push(format!(
                "V = {} m/s is below the lowest speed the fit covers ({} m/s): its range may miss the model's frequencies (assemble with --v-min {})",
                c.v_m_s, self.v_fit_min_m_s, c.v_m_s
            ));
        }
        Ok(AtPoint {
            condition: *c,
            trim,
            flight,
            mach_tables,
            assembled,
            aero,
            invariance_max_correction: invariance,
            warnings,
        })
    }
}
