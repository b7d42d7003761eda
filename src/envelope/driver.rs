//! A plant's flight condition while it runs: where it is now (moved by a schedule or by a
//! `set_flight_condition` move at its rate limits), when its model is rebuilt, and how.
//!
//! * **Where.** A [`Schedule`] gives the condition as a function of sim time; a [`Move`] walks
//!   V and the air (altitude or ρ) towards a target at constant rates (the defaults of
//!   [`crate::defaults`], `ENVELOPE_RATE_*`). A move replaces a running schedule.
//! * **When.** The model is rebuilt when V has moved [`crate::defaults::ENVELOPE_GRID_V_M_S`]
//!   or ρ the fraction [`crate::defaults::ENVELOPE_GRID_RHO_REL`] from the model's condition,
//!   and once more, exactly at the end point, when a move or schedule comes to rest. The
//!   decision is a function of sim time alone ([`EnvelopeDriver::advance`] reads no clock), so
//!   lockstep, batch and offline runs of the same schedule swap at the same steps.
//! * **How.** [`Builder::build`] assembles the family at the condition
//!   ([`super::ModelFamily::at`]: the same function as `assemble --at`), combines it with the
//!   plant's actuators (trim deflections of [`crate::unified::trim`] added to the configured ones) and
//!   discretises it: a new [`DiscretePlant`], which the running plant takes over at a step
//!   boundary with [`DiscretePlant::adopt`] (state basis kept). The builder is `Send`: a
//!   free-running plant runs it on a worker thread, never on the real-time thread.
//!
//! A model the stability policy refuses (flutter, fast divergence, unless `allow_unstable`)
//! stops the move where the last model was made, names the root, and leaves the plant as it is.

use std::sync::Arc;

use super::point::{Air, Condition, PointSpec};
use super::schedule::Schedule;
use super::{EnvelopeError, ModelFamily};
use crate::disturbance::{isa, TurbulenceFilters, TurbulenceTuner};
use crate::plant::{ActuatorSpec, DiscretePlant, PlantOptions};
use crate::unified::trim::Trim;

/// A move to a target condition; rates None take the defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    pub target: PointSpec,
    pub rate_v_m_s2: Option<f64>,
    pub rate_altitude_m_s: Option<f64>,
    /// Relative density rate, 1/s.
    pub rate_rho_rel_s: Option<f64>,
}

/// A rebuilt model and what the status reports about it.
#[derive(Debug)]
pub struct Update {
    pub condition: Condition,
    pub plant: DiscretePlant,
    pub trim: Trim,
    pub mach_tables: String,
    /// The least-damped elastic root of the model: (mode, Re λ, Im λ) in 1/s, rad/s.
    pub least_damped_elastic: Option<(String, f64, f64)>,
    pub warnings: Vec<String>,
    /// The turbulence filters at the new condition, when the plant flies through turbulence.
    pub turbulence: Option<TurbulenceFilters>,
    /// The model's unstable roots: (name, description), as the stability policy names them.
    pub unstable: Vec<(String, String)>,
    /// The change of the rigid-body coordinates that keeps the stability-axis state (u, w, q,
    /// θ, β, p, r, φ and the positions) where it is: [ξ_R; ξ̇_R]_new = T_A,new T_A,old⁻¹
    /// [ξ_R; ξ̇_R]_old, and their indices in the plant state (None without unit rigid modes).
    pub rigid_change: Option<([usize; 12], [[f64; 12]; 12])>,
}

/// The condition a model artifact's model was assembled at (its trim record).
pub fn start_condition(model: &crate::statespace::ContinuousModel) -> Condition {
    let t = &model.trim;
    Condition { v_m_s: t.v_m_s, rho_kg_m3: t.rho_kg_m3, mach: t.mach, q_pa: t.q_pa, altitude_m: None }
}

/// The least-damped elastic root of a model: (mode, Re λ, Im λ).
pub fn least_damped(asm: &crate::unified::Assembled) -> Option<(String, f64, f64)> {
    crate::analysis::named_roots(asm).ok().and_then(|roots| {
        roots
            .into_iter()
            .filter(|r| r.mode.starts_with("elastic:") && r.im > 0.0)
            .max_by(|a, b| (a.re / a.wn).total_cmp(&(b.re / b.wn)))
            .map(|r| (r.mode, r.re, r.im))
    })
}

/// Builds the plant at a condition (see the module doc). Cheap to clone, `Send`.
#[derive(Debug, Clone)]
pub struct Builder {
    pub family: Arc<ModelFamily>,
    /// The actuators with the trim deflection of the case's own condition.
    pub base_actuators: Vec<ActuatorSpec>,
    pub opts: PlantOptions,
    /// The condition the plant started at (turbulence by altitude follows the climb from it).
    pub start: Condition,
}

/// The ISA altitude of a condition (its own, or the one of its density), m.
fn altitude_of(c: &Condition) -> Option<f64> {
    c.altitude_m.or_else(|| isa::isa_altitude_for_density_m(c.rho_kg_m3))
}

impl Builder {
    /// T_A at condition `c` (V, and the trim's α0, θ0), when the model has unit rigid modes.
    fn t_a(&self, c: &Condition) -> Option<nalgebra::DMatrix<f64>> {
        let f = &self.family;
        let unit =
            f.mode_idx.len() >= 6 && f.mode_idx[..6] == [0, 1, 2, 3, 4, 5] && f.case.to_case().has_unit_rigid_modes();
        unit.then(|| {
            let t = f.trim.at(c.q_pa);
            crate::axes::modal_from_stability(
                c.v_m_s,
                t.alpha0_rad,
                t.theta0_rad,
                crate::axes::LongVar::W,
                crate::axes::LatVar::Beta,
            )
        })
    }

    /// The rigid-coordinate change from the model at `from` to the one at `to` (see
    /// [`Update::rigid_change`]); `n_actuator_states` places the model's states in the plant's.
    pub fn rigid_change(
        &self,
        from: &Condition,
        to: &Condition,
        n_actuator_states: usize,
    ) -> Option<([usize; 12], [[f64; 12]; 12])> {
        let (t_old, t_new) = (self.t_a(from)?, self.t_a(to)?);
        let m = t_new * t_old.try_inverse()?;
        let n = self.family.mode_idx.len();
        let mut idx = [0usize; 12];
        for k in 0..6 {
            idx[k] = n_actuator_states + k;
            idx[6 + k] = n_actuator_states + n + k;
        }
        let mut a = [[0.0; 12]; 12];
        for (r, row) in a.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = m[(r, c)];
            }
        }
        Some((idx, a))
    }

    /// The plant at `c`, taking over from the model at `from`; with `turbulence` (the running
    /// generator's [`TurbulenceTuner`]) also its filters at `c` (V, and the climb from the start
    /// condition for turbulence by altitude).
    pub fn build(
        &self,
        c: &Condition,
        from: &Condition,
        turbulence: Option<&TurbulenceTuner>,
    ) -> Result<Update, String> {
        let at = self.family.at(c).map_err(|e| e.to_string())?;
        let mut acts = self.base_actuators.clone();
        for (a, d) in acts.iter_mut().zip(&at.trim.delta_rad) {
            a.trim += d;
            if !a.limits.contains(a.trim) {
                return Err(format!(
                    "the trim deflection {:.4} rad at V = {} m/s is outside the actuator's limits [{}, {}]",
                    a.trim, c.v_m_s, a.limits.min, a.limits.max
                ));
            }
        }
        let plant = DiscretePlant::new(&at.assembled.model, &acts, self.opts)
            .map_err(|e| format!("at V = {} m/s, rho = {:.5} kg/m3 (Mach {:.4}): {e}", c.v_m_s, c.rho_kg_m3, c.mach))?;
        let least = least_damped(&at.assembled);
        let rigid_change = self.rigid_change(from, c, plant.combined().n_actuator_states);
        let unstable = plant.unstable_modes().iter().map(|m| (m.name.clone(), m.describe())).collect();
        let turbulence = match turbulence {
            None => None,
            Some(t) => {
                let climb_m = match (altitude_of(c), altitude_of(&self.start)) {
                    (Some(h), Some(h0)) => h - h0,
                    _ => 0.0,
                };
                Some(t.filters_for(c.v_m_s, climb_m).map_err(|e| {
                    format!("at V = {} m/s, rho = {:.5} kg/m3: the turbulence: {e}", c.v_m_s, c.rho_kg_m3)
                })?)
            }
        };
        Ok(Update {
            condition: *c,
            plant,
            trim: at.trim,
            mach_tables: at.mach_tables,
            least_damped_elastic: least,
            warnings: at.warnings,
            turbulence,
            unstable,
            rigid_change,
        })
    }
}

/// See the module doc.
#[derive(Debug)]
pub struct EnvelopeDriver {
    pub builder: Builder,
    schedule: Option<Schedule>,
    mv: Option<Move>,
    now: PointSpec,
    /// Condition of the plant's model.
    model: Condition,
    /// A rebuild asked for and not yet taken over (free-running).
    pending: bool,
    /// Why the last move was stopped, if it was.
    pub refused: Option<String>,
    pub updates: u64,
    pub trim: Trim,
    pub mach_tables: String,
    pub least_damped_elastic: Option<(String, f64, f64)>,
    /// Warnings not yet printed (each once).
    pub new_warnings: Vec<String>,
    warned: Vec<String>,
    /// Names of the unstable roots of the plant's model (warned about once on entering).
    unstable: Vec<(String, String)>,
    resting: bool,
    /// What [`EnvelopeDriver::reset`] returns to: the start's trim, Mach tables, least-damped
    /// root and unstable roots.
    start_record: StartRecord,
}

/// The start's trim, Mach tables, least-damped elastic root and unstable roots.
type StartRecord = (Trim, String, Option<(String, f64, f64)>, Vec<(String, String)>);

fn approach(x: f64, target: f64, step: f64) -> f64 {
    if (target - x).abs() <= step {
        target
    } else {
        x + step * (target - x).signum()
    }
}

impl EnvelopeDriver {
    /// A driver for `plant`, whose model is the family's at `start` (its trim deflections are
    /// the plant's actuator trims).
    pub fn new(family: Arc<ModelFamily>, plant: &DiscretePlant, start: Condition) -> Result<Self, EnvelopeError> {
        let trim = family.trim.at(start.q_pa);
        let mut base = plant.actuators().to_vec();
        for (a, d) in base.iter_mut().zip(&trim.delta_rad) {
            a.trim -= d;
        }
        let (_, mach_tables, _) = family.aero_at(start.mach)?;
        let least_damped_elastic = family.at(&start).ok().and_then(|at| least_damped(&at.assembled));
        let unstable: Vec<(String, String)> =
            plant.unstable_modes().iter().map(|m| (m.name.clone(), m.describe())).collect();
        let start_record = (trim.clone(), mach_tables.clone(), least_damped_elastic.clone(), unstable.clone());
        Ok(EnvelopeDriver {
            builder: Builder { family, base_actuators: base, opts: *plant.options(), start },
            schedule: None,
            mv: None,
            now: PointSpec { v_m_s: start.v_m_s, air: Air::RhoKgM3(start.rho_kg_m3) },
            model: start,
            pending: false,
            refused: None,
            updates: 0,
            trim,
            mach_tables,
            least_damped_elastic,
            new_warnings: Vec::new(),
            warned: Vec::new(),
            unstable,
            resting: true,
            start_record,
        })
    }

    /// Back to the start condition with the start's model (the caller puts the start plant
    /// back): a schedule flies again from sim time 0, a move is dropped, a refusal forgotten.
    /// The update count goes on. Allocates (copies of the start's record).
    pub fn reset(&mut self) {
        let start = self.builder.start;
        self.mv = None;
        self.now = PointSpec { v_m_s: start.v_m_s, air: Air::RhoKgM3(start.rho_kg_m3) };
        self.model = start;
        self.pending = false;
        self.refused = None;
        self.resting = self.schedule.is_none();
        let (trim, mach, least, unstable) = self.start_record.clone();
        (self.trim, self.mach_tables, self.least_damped_elastic, self.unstable) = (trim, mach, least, unstable);
    }

    /// The condition of the plant's model now.
    pub fn model_condition(&self) -> &Condition {
        &self.model
    }

    /// Where the condition is now (between model updates it runs ahead of the model).
    pub fn now(&self) -> PointSpec {
        self.now
    }

    /// A schedule or a move is still changing the condition.
    pub fn is_moving(&self) -> bool {
        !self.resting
    }

    /// A model update was asked for and is not taken over yet (free-running).
    pub fn pending(&self) -> bool {
        self.pending
    }

    pub fn has_schedule(&self) -> bool {
        self.schedule.is_some()
    }

    /// Flies `s` from sim time 0 (replaces a move).
    pub fn set_schedule(&mut self, s: Schedule) {
        self.mv = None;
        self.schedule = Some(s);
        self.refused = None;
        self.resting = false;
    }

    /// Starts a move (replaces a schedule). Refused, with nothing changed, when the target or a
    /// rate is bad or its Mach is outside the tables.
    pub fn set_move(&mut self, m: Move) -> Result<(), EnvelopeError> {
        let c = m.target.resolve(&self.builder.family.case.flight)?;
        self.builder.family.aero_at(c.mach)?;
        for (field, r) in [
            ("rate_V_m_s2", m.rate_v_m_s2),
            ("rate_altitude_m_s", m.rate_altitude_m_s),
            ("rate_rho_rel_s", m.rate_rho_rel_s),
        ] {
            if let Some(r) = r {
                if !(r.is_finite() && r > 0.0) {
                    return Err(EnvelopeError::Field { field, message: format!("{r} is not finite and > 0") });
                }
            }
        }
        // The air is walked in the target's terms: a density now becomes an altitude.
        if let (Air::AltitudeM(_), Air::RhoKgM3(rho)) = (m.target.air, self.now.air) {
            let h = isa::isa_altitude_for_density_m(rho).ok_or_else(|| EnvelopeError::Field {
                field: "altitude_m",
                message: format!("the plant's density {rho} kg/m3 has no ISA altitude; give rho_kg_m3"),
            })?;
            self.now.air = Air::AltitudeM(h);
        }
        if let (Air::RhoKgM3(_), Air::AltitudeM(h)) = (m.target.air, self.now.air) {
            self.now.air = Air::RhoKgM3(
                isa::isa_density_kg_m3(h)
                    .map_err(|e| EnvelopeError::Field { field: "altitude_m", message: e.to_string() })?,
            );
        }
        self.schedule = None;
        self.mv = Some(m);
        self.refused = None;
        self.resting = false;
        Ok(())
    }

    /// Moves the condition to sim time `t_s` (one step of `dt_s` since the last call) and says
    /// whether a model update is due, and at which condition. Reads no clock; allocation-free.
    pub fn advance(&mut self, t_s: f64, dt_s: f64) -> Option<Condition> {
        let resting = match (&self.schedule, &self.mv) {
            (Some(s), _) => {
                self.now = s.point_at(t_s);
                t_s >= s.end_s()
            }
            (None, Some(m)) => {
                let rv = m.rate_v_m_s2.unwrap_or(crate::defaults::ENVELOPE_RATE_V_M_S2);
                let v = approach(self.now.v_m_s, m.target.v_m_s, rv * dt_s);
                let air = match (self.now.air, m.target.air) {
                    (Air::AltitudeM(h), Air::AltitudeM(ht)) => {
                        let r = m.rate_altitude_m_s.unwrap_or(crate::defaults::ENVELOPE_RATE_ALTITUDE_M_S);
                        Air::AltitudeM(approach(h, ht, r * dt_s))
                    }
                    (Air::RhoKgM3(r), Air::RhoKgM3(rt)) => {
                        let rate = m.rate_rho_rel_s.unwrap_or(crate::defaults::ENVELOPE_RATE_RHO_REL_S);
                        Air::RhoKgM3(approach(r, rt, rate * rt * dt_s))
                    }
                    // A target at the case's density, or in the other terms than now (set_move
                    // converts the air to the target's terms): the air stays.
                    (now, _) => now,
                };
                self.now = PointSpec { v_m_s: v, air };
                let at_target = v == m.target.v_m_s && (air == m.target.air || m.target.air == Air::Case);
                if at_target {
                    self.mv = None;
                }
                at_target
            }
            (None, None) => return None,
        };
        self.resting = resting;
        if self.pending {
            return None;
        }
        let c = self.now.resolve(&self.builder.family.case.flight).ok()?;
        let dv = (c.v_m_s - self.model.v_m_s).abs();
        let drho = (c.rho_kg_m3 - self.model.rho_kg_m3).abs() / self.model.rho_kg_m3;
        let moved = dv > 0.0 || drho > 0.0;
        let due = dv >= crate::defaults::ENVELOPE_GRID_V_M_S
            || drho >= crate::defaults::ENVELOPE_GRID_RHO_REL
            || (resting && moved);
        if due {
            self.pending = true;
            Some(c)
        } else {
            None
        }
    }

    /// The plant took `u` over (or `u` is given back because the swap was refused).
    pub fn taken_over(&mut self, u: &mut Update) {
        self.pending = false;
        self.model = u.condition;
        self.updates += 1;
        std::mem::swap(&mut self.trim, &mut u.trim);
        std::mem::swap(&mut self.mach_tables, &mut u.mach_tables);
        std::mem::swap(&mut self.least_damped_elastic, &mut u.least_damped_elastic);
        for w in u.warnings.drain(..) {
            self.warn_once(w.clone(), w);
        }
        // Crossing into instability (only possible with allow_unstable for the roots the policy
        // refuses; slow divergences always run): once per root.
        for (name, describe) in &u.unstable {
            if !self.unstable.iter().any(|(n, _)| n == name) {
                let c = &self.model;
                let text = format!(
                    "flight condition V = {:.3} m/s, rho = {:.5} kg/m3 (Mach {:.4}): the model is now open-loop unstable in {name}: {describe}; it runs",
                    c.v_m_s, c.rho_kg_m3, c.mach
                );
                self.warn_once(format!("unstable:{name}"), text);
            }
        }
        std::mem::swap(&mut self.unstable, &mut u.unstable);
    }

    /// The warnings not printed yet (each once); allocates only when there is one.
    pub fn take_new_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.new_warnings)
    }

    /// Queues `text` for printing unless `key` was warned about before.
    fn warn_once(&mut self, key: String, text: String) {
        if !self.warned.contains(&key) {
            self.warned.push(key);
            self.new_warnings.push(text);
        }
    }

    /// The condition the next update is asked for: a free-running worker builds at it, from
    /// the model's condition.
    pub fn request(&self) -> Condition {
        self.model
    }

    /// The update at the pending condition failed: stop where the model is.
    pub fn failed(&mut self, why: String) {
        self.pending = false;
        self.schedule = None;
        self.mv = None;
        self.now = PointSpec { v_m_s: self.model.v_m_s, air: Air::RhoKgM3(self.model.rho_kg_m3) };
        if !self.warned.contains(&why) {
            self.warned.push(why.clone());
            self.new_warnings.push(format!("flight condition held: {why}"));
        }
        self.refused = Some(why);
    }

    /// Deterministic modes: advance to the step at `t_s`, and when an update is due build it
    /// now and let `plant` take it over. Returns the update, which holds the replaced model's
    /// plant (to be dropped by the caller, outside any real-time section) and the turbulence
    /// filters at the new condition (when `turbulence` was given).
    pub fn step_boundary(
        &mut self,
        t_s: f64,
        dt_s: f64,
        plant: &mut DiscretePlant,
        turbulence: Option<&TurbulenceTuner>,
    ) -> Option<Update> {
        let c = self.advance(t_s, dt_s)?;
        match self.builder.build(&c, &self.model, turbulence) {
            Ok(mut u) => match plant.adopt(&mut u.plant) {
                Ok(()) => {
                    if let Some((idx, m)) = &u.rigid_change {
                        plant.transform_states(idx, m);
                    }
                    self.taken_over(&mut u);
                    Some(u)
                }
                Err(e) => {
                    self.failed(e.to_string());
                    None
                }
            },
            Err(e) => {
                self.failed(e);
                None
            }
        }
    }
}
