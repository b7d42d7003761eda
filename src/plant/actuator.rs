//! Control-surface actuator models: continuous state space per surface and the saturation of
//! the discrete actuator state.
//!
//! Owns: the actuator transfer functions, their state-space realisation (states δ, δ̇[, δ̈]),
//! limits, and the clamp that is applied to the actuator part of the plant state after every
//! discrete step. Reads no clock and does no I/O.
//!
//! # Models
//!
//! * **Third order (default, ZAERO ASE form)**: δ/δ_cmd = a0 / (s³ + a2 s² + a1 s + a0).
//!   Controllable canonical realisation with states x = [δ, δ̇, δ̈]:
//!   ẋ₃ = −a0 δ − a1 δ̇ − a2 δ̈ + a0 δ_cmd. No feedthrough.
//!   [`ActuatorDynamics::third_order_butterworth`] builds the coefficients from a bandwidth ω_b as
//!   a third-order Butterworth filter, (s/ω_b)³ + 2 (s/ω_b)² + 2 (s/ω_b) + 1, i.e.
//!   a2 = 2 ω_b, a1 = 2 ω_b², a0 = ω_b³; its −3 dB frequency is exactly ω_b, the DC gain is 1 and
//!   the poles are ω_b·{−1, −½ ± i√3/2} (ζ = 0.5 for the complex pair, 8 % step overshoot).
//!   The default bandwidth is [`DEFAULT_BANDWIDTH_RAD_S`] = 20 rad/s (≈ 3.2 Hz), a typical
//!   electro-hydraulic surface actuator.
//! * **Second order (option)**: δ/δ_cmd = ωn² / (s² + 2ζωn s + ωn²), states x = [δ, δ̇]. The
//!   aeroelastic model also needs δ̈, which is not a state here: it is the state equation itself,
//!   δ̈ = −ωn² δ − 2ζωn δ̇ + ωn² δ_cmd, i.e. an output with a **direct feedthrough** from δ_cmd.
//!   The combined system ([`crate::plant::discrete`]) carries that feedthrough into the model's
//!   δ̈ input columns (B_δ̈ · ωn² lands in the combined B matrix, D_δ̈ · ωn² in the combined D).
//!
//! * **First order (the engine)**: δ/δ_cmd = 1/(τ s + 1), state x = [δ]. δ̇ = (δ_cmd − δ)/τ is
//!   a feedthrough output; δ̈ would need the command's own rate, so this model is only for a
//!   channel without δ̇ or δ̈ terms in the model (the throttle: thrust acts through δ alone;
//!   [`crate::plant::discrete::combine`] refuses it on any other channel). Its rate limit
//!   clamps nothing (δ̇ is not a state); the position limits clamp δ.
//!
//! # Limits: a saturation of the discrete actuator state
//!
//! The limits are **not** part of the linear model (the ZOH transition matrix is exact only for
//! the linear system). After each discrete step the actuator state is clamped:
//!
//! 1. δ to [min, max]; if δ sits on a stop and δ̇ points outward, δ̇ is set to 0 (and for the
//!    third-order model an outward δ̈ too): a hard mechanical stop.
//! 2. δ̇ to [−rate, +rate]; for the third-order model, if δ̇ sits on the rate limit and δ̈ points
//!    outward, δ̈ is set to 0 (a saturated valve: the rate cannot grow).
//!
//! This is a saturation of the sampled state, so its effect is resolved to one sample: within a
//! step the plant is linear. At rates well above the actuator bandwidth (the plant's normal
//! operation) this is the usual discrete-time rate/position limiter.
//!
//! Limits are in absolute surface deflection (rad), the coordinates of the commands; the linear
//! model is a perturbation model, so the plant subtracts the trim deflection `trim` before the
//! state equation and the clamp works on [min − trim, max − trim].

pub use crate::defaults::{
    ACTUATOR_BANDWIDTH_RAD_S as DEFAULT_BANDWIDTH_RAD_S, ACTUATOR_MAX_RAD as DEFAULT_MAX_RAD,
    ACTUATOR_MIN_RAD as DEFAULT_MIN_RAD, ACTUATOR_RATE_RAD_S as DEFAULT_RATE_RAD_S, ACTUATOR_ZETA as DEFAULT_ZETA,
};

/// Linear actuator dynamics, δ/δ_cmd.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorDynamics {
    /// a0 / (s³ + a2 s² + a1 s + a0) (ZAERO ASE form); states δ, δ̇, δ̈.
    ThirdOrder { a0: f64, a1: f64, a2: f64 },
    /// ωn² / (s² + 2ζωn s + ωn²); states δ, δ̇; δ̈ is a feedthrough output.
    SecondOrder { wn: f64, zeta: f64 },
    /// 1/(τ s + 1) (an engine's lag); state δ; δ̇ is a feedthrough output.
    FirstOrder { tau_s: f64 },
}

impl Default for ActuatorDynamics {
    fn default() -> Self {
        Self::third_order_butterworth(DEFAULT_BANDWIDTH_RAD_S)
    }
}

/// Continuous state space of one actuator: ẋ = A x + B δ_cmd, [δ, δ̇, δ̈]ᵀ = C x + D δ_cmd.
/// Only the leading `order` rows/columns are meaningful.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorStateSpace {
    pub order: usize,
    pub a: [[f64; 3]; 3],
    pub b: [f64; 3],
    /// Rows: δ, δ̇, δ̈.
    pub c: [[f64; 3]; 3],
    /// Feedthrough into δ, δ̇, δ̈ (only δ̈ of the second-order model is non-zero).
    pub d: [f64; 3],
}

impl ActuatorDynamics {
    /// Third-order Butterworth with −3 dB bandwidth `bw` rad/s: a2 = 2bw, a1 = 2bw², a0 = bw³.
    pub fn third_order_butterworth(bw: f64) -> Self {
        Self::ThirdOrder { a0: bw * bw * bw, a1: 2.0 * bw * bw, a2: 2.0 * bw }
    }

    /// Second order with natural frequency `wn` rad/s and damping `zeta`.
    pub fn second_order(wn: f64, zeta: f64) -> Self {
        Self::SecondOrder { wn, zeta }
    }

    /// Number of states (3, 2 or 1).
    pub fn order(&self) -> usize {
        match self {
            Self::ThirdOrder { .. } => 3,
            Self::SecondOrder { .. } => 2,
            Self::FirstOrder { .. } => 1,
        }
    }

    /// Checks that the coefficients are finite and the actuator is asymptotically stable with
    /// unit DC gain. Returns a human-readable reason (naming the coefficient) on failure.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Self::ThirdOrder { a0, a1, a2 } => {
                for (k, v) in [("a0", a0), ("a1", a1), ("a2", a2)] {
                    if !v.is_finite() || v <= 0.0 {
                        return Err(format!("{k}: must be > 0 (Hurwitz), got {v}"));
                    }
                }
                // Routh–Hurwitz for s³ + a2 s² + a1 s + a0.
                if a2 * a1 <= a0 {
                    return Err(format!(
                        "a0/a1/a2: not stable (Routh–Hurwitz needs a2·a1 > a0, got {} ≤ {a0})",
                        a2 * a1
                    ));
                }
                Ok(())
            }
            Self::SecondOrder { wn, zeta } => {
                if !wn.is_finite() || wn <= 0.0 {
                    return Err(format!("wn: must be > 0, got {wn}"));
                }
                if !zeta.is_finite() || zeta <= 0.0 {
                    return Err(format!("zeta: must be > 0, got {zeta}"));
                }
                Ok(())
            }
            Self::FirstOrder { tau_s } => {
                if !tau_s.is_finite() || tau_s <= 0.0 {
                    return Err(format!("lag_s: must be > 0, got {tau_s}"));
                }
                Ok(())
            }
        }
    }

    /// The continuous state-space realisation (see the module docs).
    pub fn state_space(&self) -> ActuatorStateSpace {
        match *self {
            Self::ThirdOrder { a0, a1, a2 } => ActuatorStateSpace {
                order: 3,
                a: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-a0, -a1, -a2]],
                b: [0.0, 0.0, a0],
                c: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                d: [0.0, 0.0, 0.0],
            },
            Self::SecondOrder { wn, zeta } => {
                let w2 = wn * wn;
                let c1 = 2.0 * zeta * wn;
                ActuatorStateSpace {
                    order: 2,
                    a: [[0.0, 1.0, 0.0], [-w2, -c1, 0.0], [0.0; 3]],
                    b: [0.0, w2, 0.0],
                    // δ̈ = −ωn² δ − 2ζωn δ̇ + ωn² δ_cmd: the state equation, with feedthrough.
                    c: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-w2, -c1, 0.0]],
                    d: [0.0, 0.0, w2],
                }
            }
            Self::FirstOrder { tau_s } => {
                let w = 1.0 / tau_s;
                ActuatorStateSpace {
                    order: 1,
                    a: [[-w, 0.0, 0.0], [0.0; 3], [0.0; 3]],
                    b: [w, 0.0, 0.0],
                    // δ̇ = (δ_cmd − δ)/τ; δ̈ (without the command's rate) = −δ̇/τ.
                    c: [[1.0, 0.0, 0.0], [-w, 0.0, 0.0], [w * w, 0.0, 0.0]],
                    d: [0.0, w, -w * w],
                }
            }
        }
    }
}

/// Position (rad) and rate (rad/s) limits, in absolute surface deflection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorLimits {
    pub min: f64,
    pub max: f64,
    pub rate: f64,
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        Self { min: DEFAULT_MIN_RAD, max: DEFAULT_MAX_RAD, rate: DEFAULT_RATE_RAD_S }
    }
}

impl ActuatorLimits {
    /// min < max, rate > 0, all finite (±∞ allowed for "no limit" except NaN).
    pub fn validate(&self) -> Result<(), String> {
        if self.min.is_nan() || self.max.is_nan() || self.min >= self.max {
            return Err(format!("min_rad/max_rad: need min < max, got min {} and max {}", self.min, self.max));
        }
        if self.rate.is_nan() || self.rate <= 0.0 {
            return Err(format!("rate_rad_s: must be > 0, got {}", self.rate));
        }
        Ok(())
    }

    /// Whether an absolute deflection is within [min, max].
    pub fn contains(&self, delta: f64) -> bool {
        delta >= self.min && delta <= self.max
    }
}

/// Everything about one surface's actuator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorSpec {
    pub dynamics: ActuatorDynamics,
    pub limits: ActuatorLimits,
    /// Trim deflection (absolute, rad): the deflection at which the linear model's δ is zero.
    /// Must lie within the limits.
    pub trim: f64,
}

impl ActuatorSpec {
    pub fn validate(&self) -> Result<(), String> {
        self.dynamics.validate()?;
        self.limits.validate()?;
        if !self.trim.is_finite() || !self.limits.contains(self.trim) {
            return Err(format!(
                "trim_rad: must lie within [min_rad, max_rad] = [{}, {}], got {}",
                self.limits.min, self.limits.max, self.trim
            ));
        }
        Ok(())
    }
}

/// The clamp of one actuator's state inside the plant state vector (perturbation coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorClamp {
    /// Index of δ in the plant state; δ̇ follows, then δ̈ for the third-order model.
    pub offset: usize,
    pub order: usize,
    /// Position limits in perturbation coordinates (min − trim, max − trim).
    pub lo: f64,
    pub hi: f64,
    pub rate: f64,
}

impl ActuatorClamp {
    pub fn new(offset: usize, spec: &ActuatorSpec) -> Self {
        Self {
            offset,
            order: spec.dynamics.order(),
            lo: spec.limits.min - spec.trim,
            hi: spec.limits.max - spec.trim,
            rate: spec.limits.rate,
        }
    }

    /// Applies the position and rate saturation (module docs) to the plant state `x`.
    /// Returns true if any component was changed.
    #[inline]
    pub fn apply(&self, x: &mut [f64]) -> bool {
        let o = self.offset;
        let third = self.order == 3;
        let mut hit = false;
        let d = x[o];
        if d > self.hi {
            x[o] = self.hi;
            hit = true;
        } else if d < self.lo {
            x[o] = self.lo;
            hit = true;
        }
        if self.order == 1 {
            // δ̇ is not a state of the first-order model: nothing else to clamp.
            return hit;
        }
        let at_hi = x[o] >= self.hi;
        let at_lo = x[o] <= self.lo;
        if at_hi || at_lo {
            let outward = |v: f64| (at_hi && v > 0.0) || (at_lo && v < 0.0);
            if outward(x[o + 1]) {
                x[o + 1] = 0.0;
                hit = true;
            }
            if third && outward(x[o + 2]) {
                x[o + 2] = 0.0;
                hit = true;
            }
        }
        let r = x[o + 1];
        if r > self.rate {
            x[o + 1] = self.rate;
            hit = true;
        } else if r < -self.rate {
            x[o + 1] = -self.rate;
            hit = true;
        }
        if third {
            let r = x[o + 1];
            if (r >= self.rate && x[o + 2] > 0.0) || (r <= -self.rate && x[o + 2] < 0.0) {
                x[o + 2] = 0.0;
                hit = true;
            }
        }
        hit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_coefficients_and_validation() {
        let d = ActuatorDynamics::third_order_butterworth(20.0);
        assert_eq!(d, ActuatorDynamics::ThirdOrder { a0: 8000.0, a1: 800.0, a2: 40.0 });
        assert!(d.validate().is_ok());
        // |H(iω_b)|² = 1/2 for the Butterworth form: a0² / |(-iω³) - a2 ω² + i a1 ω + a0|².
        let w: f64 = 20.0;
        let (re, im) = (8000.0 - 40.0 * w * w, 800.0 * w - w * w * w);
        assert!(((8000.0f64 * 8000.0) / (re * re + im * im) - 0.5).abs() < 1e-12);
        assert!(ActuatorDynamics::ThirdOrder { a0: 100.0, a1: 1.0, a2: 1.0 }.validate().is_err());
        assert!(ActuatorDynamics::second_order(-1.0, 0.7).validate().is_err());
        assert!(ActuatorLimits { min: 0.1, max: 0.1, rate: 1.0 }.validate().is_err());
        let s = ActuatorSpec { trim: 1.0, ..Default::default() };
        assert!(s.validate().unwrap_err().contains("trim_rad"));
    }

    #[test]
    fn second_order_realisation_has_accel_feedthrough() {
        let ss = ActuatorDynamics::second_order(10.0, 0.5).state_space();
        assert_eq!(ss.order, 2);
        assert_eq!(ss.c[2], [-100.0, -10.0, 0.0]);
        assert_eq!(ss.d, [0.0, 0.0, 100.0]);
    }
}
