//! Drives the plant's gust inputs from a [`Disturbances`] aggregate (turbulence and scheduled
//! 1 − cos gusts), one sample per plant step.
//!
//! The gust angle g of each gust axis of the model is a state of the plant (an integrator; see
//! [`super::discrete`]), driven by its rate held over the step. [`GustInput::rates`] samples the
//! disturbances at the end of the step, t_k+1, and returns (g(t_k+1) − g(t_k))/dt: the plant's g
//! then equals the sampled profile at every step (exactly, not to discretisation error), is
//! linear in between, and the rate the aerodynamics sees (the A1 and lag terms of the gust
//! columns) is the derivative of that piecewise-linear g. So the generator's statistics at the
//! samples (variance, PSD) are the plant's, whatever dt.
//!
//! Longitudinal turbulence u_g has no column in Q_hG and is not applied. Allocation-free; no
//! clock: the caller gives the plant time.

use super::{DiscretePlant, StepOutcome};
use crate::disturbance::{DisturbanceError, Disturbances, GustAxis, OneMinusCosine};

/// Most gust axes a model has (w_gust, v_gust).
pub const MAX_GUST_AXES: usize = 2;

/// Errors setting up the gust input.
#[derive(Debug, thiserror::Error)]
pub enum GustInputError {
    #[error(
        "the model has no gust inputs (its case has no [aero.gust] columns), so gusts and turbulence cannot be applied"
    )]
    NoGustInputs,
    #[error("the model has no '{0}' gust input; it has {1}")]
    MissingAxis(&'static str, String),
    #[error("unknown gust input '{0}' in the model")]
    UnknownAxis(String),
    #[error(transparent)]
    Disturbance(#[from] DisturbanceError),
}

/// Step `step_index` → `step_index + 1` of `plant` with the surface commands `u_cmd`, flying
/// through `gust` when given (sampled at the end of the step, t = (step_index + 1)·dt): the one
/// stepping sequence of the runtime, offline simulation and the example controller's offline
/// loop, so their runs are bit-identical. Allocation-free.
#[inline]
pub fn step_through(
    plant: &mut DiscretePlant,
    gust: Option<&mut GustInput>,
    step_index: u64,
    u_cmd: &[f64],
    y: &mut [f64],
) -> StepOutcome {
    match gust {
        None => plant.step(u_cmd, y),
        Some(g) => {
            let rates = g.rates((step_index + 1) as f64 * plant.dt_s());
            plant.step_with_gust(u_cmd, rates, y)
        }
    }
}

/// The gust inputs of one plant.
#[derive(Debug, Clone)]
pub struct GustInput {
    initial: Disturbances,
    now: Disturbances,
    axes: [GustAxis; MAX_GUST_AXES],
    ng: usize,
    dt_s: f64,
    prev: [f64; MAX_GUST_AXES],
    rate: [f64; MAX_GUST_AXES],
    seed: Option<u64>,
}

impl GustInput {
    /// `model_gusts` are the plant's gust axes ([`super::DiscretePlant::gusts`]); `dt_s` its
    /// step. Refused when the disturbances need an axis the model lacks.
    pub fn new(disturbances: Disturbances, model_gusts: &[String], dt_s: f64) -> Result<Self, GustInputError> {
        if model_gusts.is_empty() {
            return Err(GustInputError::NoGustInputs);
        }
        let mut axes = [GustAxis::Vertical; MAX_GUST_AXES];
        if model_gusts.len() > MAX_GUST_AXES {
            return Err(GustInputError::UnknownAxis(model_gusts.join(", ")));
        }
        for (slot, g) in axes.iter_mut().zip(model_gusts) {
            *slot = GustAxis::from_name(g).ok_or_else(|| GustInputError::UnknownAxis(g.clone()))?;
        }
        let ng = model_gusts.len();
        let has = |a: GustAxis| axes[..ng].contains(&a);
        if let Some(t) = disturbances.turbulence() {
            let on = t.spec().axes;
            for (need, axis) in [(on.w, GustAxis::Vertical), (on.v, GustAxis::Lateral)] {
                if need && !has(axis) {
                    return Err(GustInputError::MissingAxis(axis.name(), model_gusts.join(", ")));
                }
            }
        }
        for g in disturbances.scheduled() {
            if !has(g.axis()) {
                return Err(GustInputError::MissingAxis(g.axis().name(), model_gusts.join(", ")));
            }
        }
        let seed = disturbances.turbulence().map(|t| t.spec().seed);
        let mut me = GustInput {
            now: disturbances.clone(),
            initial: disturbances,
            axes,
            ng,
            dt_s,
            prev: [0.0; MAX_GUST_AXES],
            rate: [0.0; MAX_GUST_AXES],
            seed,
        };
        me.restart();
        Ok(me)
    }

    /// The gust angles at t = 0 (after [`new`](Self::new) or [`reset`](Self::reset)): the
    /// plant's gust states should start there ([`super::DiscretePlant::set_gust_angles`]).
    pub fn initial_angles(&self) -> &[f64] {
        &self.prev[..self.ng]
    }

    fn restart(&mut self) {
        let v = self.now.airspeed_m_s();
        let g = self.now.step(0.0);
        for k in 0..self.ng {
            self.prev[k] = self.axes[k].angle(g, v);
        }
        self.rate = [0.0; MAX_GUST_AXES];
    }

    /// Back to t = 0: the configured gusts re-armed, the start's airspeed and turbulence filters,
    /// turbulence restarted from its seed (the same sequence again). Allocation-free.
    pub fn reset(&mut self) {
        // The whole aggregate (gusts, airspeed, the turbulence's filters at the start condition):
        // plain arrays, no allocation.
        self.now.clone_from(&self.initial);
        if let (Some(t), Some(seed)) = (self.now.turbulence_mut(), self.seed) {
            t.reset(seed);
        }
        self.restart();
    }

    /// Schedules a 1 − cos gust (start time on the plant's clock).
    pub fn schedule(&mut self, gust: OneMinusCosine) -> Result<(), GustInputError> {
        if !self.axes[..self.ng].contains(&gust.axis()) {
            return Err(GustInputError::MissingAxis(gust.axis().name(), self.axis_names()));
        }
        self.now.schedule_gust(gust)?;
        Ok(())
    }

    fn axis_names(&self) -> String {
        self.axes[..self.ng].iter().map(|a| a.name()).collect::<Vec<_>>().join(", ")
    }

    /// Gust-angle rates over the step that ends at `t_next_s` (one per gust axis of the model):
    /// samples the disturbances at `t_next_s` (call once per step, in order). Allocation-free.
    #[inline]
    pub fn rates(&mut self, t_next_s: f64) -> &[f64] {
        let v = self.now.airspeed_m_s();
        let g = self.now.step(t_next_s);
        for k in 0..self.ng {
            let a = self.axes[k].angle(g, v);
            self.rate[k] = (a - self.prev[k]) / self.dt_s;
            self.prev[k] = a;
        }
        &self.rate[..self.ng]
    }

    /// A moving flight condition: the airspeed is `airspeed_m_s` from plant time `t_s` on (the
    /// gust angles w_G/V at it, the discrete gusts flown by distance:
    /// [`Disturbances::set_airspeed`]). Allocation-free.
    pub fn set_airspeed(&mut self, t_s: f64, airspeed_m_s: f64) {
        self.now.set_airspeed(t_s, airspeed_m_s);
    }

    /// What the turbulence's filters at another condition are built from (None without
    /// turbulence): plain data, for a model-builder thread.
    pub fn turbulence_tuner(&self) -> Option<crate::disturbance::TurbulenceTuner> {
        self.now.turbulence().map(|t| t.tuner())
    }

    /// The turbulence goes on with the filters `f` (same field, same noise streams; see
    /// [`crate::disturbance::Turbulence::adopt`]). Allocation-free.
    pub fn adopt_turbulence(&mut self, f: &crate::disturbance::TurbulenceFilters) {
        self.now.adopt_turbulence(f);
    }

    /// Gusts still scheduled (at most [`crate::disturbance::GUST_CAPACITY`]).
    pub fn pending_gusts(&self) -> usize {
        self.now.pending_gusts()
    }
}
