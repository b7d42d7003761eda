//! Atmospheric disturbances for the plant: discrete gusts and continuous turbulence, stepped at
//! the plant time step and returned as gust velocities.
//!
//! This file owns the types every submodule shares (axes, gust velocity, turbulence level and
//! model, the error type) and the gust-angle conversion the plant consumes.
//!
//! * [`discrete`]: the 1 − cos gust, the CS-25.341(a) design gust velocity and the Pratt–Walker
//!   gust load factor (NACA Report 1206, 1954).
//! * [`isa`]: the ISA density ratio used to turn equivalent into true airspeed.
//! * [`shaping`]: Dryden and von Kármán spectra (MIL-F-8785C, MIL-HDBK-1797) and their rational
//!   shaping filters.
//! * [`milspec`]: turbulence intensities and scale lengths by altitude and level (MIL-F-8785C).
//! * [`vanloan`]: exact discretisation of a filter driven by continuous white noise.
//! * [`turbulence`]: the seeded, allocation-free turbulence generator.
//! * [`disturbances`]: the aggregate the plant steps (turbulence plus scheduled gusts).
//! * [`config`]: command-line gust and turbulence specs and the TOML configuration.
//!
//! # Axes and signs
//! Gust velocities are the velocity of the air mass, resolved in the stability axes of the
//! reference flight condition (x forward along the flight path, y to starboard, z down), under
//! Taylor's frozen-turbulence hypothesis (the aircraft crosses a frozen field at airspeed V, so
//! distance is x = V t):
//! * `u_m_s` is positive along +x (air moving forward, with the aircraft): it lowers the airspeed,
//!   ΔV = −u_g.
//! * `v_m_s` is positive along +y (air moving to starboard): the relative wind then comes from the
//!   left, a sideslip increment Δβ = −v_g / V.
//! * `w_m_s` is positive **upward** (along −z, air moving up): the relative wind then comes from
//!   below, an angle-of-attack increment Δα = +w_g / V.
//!
//! [`gust_angles`] returns exactly these increments (α_g, β_g), to be added to the aircraft's α and β.
//!
//! # Determinism and allocation
//! Every transcendental function goes through the pure-Rust `libm` crate and random numbers come
//! from ChaCha8, so the same inputs and seed give bit-identical outputs on every platform. The
//! stepping functions ([`Turbulence::step`], [`Disturbances::step`], [`OneMinusCosine::velocity_m_s`])
//! allocate nothing and read no clock.

pub mod config;
pub mod discrete;
pub mod disturbances;
pub mod isa;
pub mod milspec;
mod normal;
pub mod shaping;
pub mod turbulence;
pub mod vanloan;

#[cfg(test)]
mod tests;

use std::ops::Add;

use serde::Deserialize;

pub use config::{
    parse_gust_spec, parse_turbulence, parse_turbulence_spec, DisturbanceConfig, GustConfig, TurbulenceConfig,
};
pub use discrete::{
    cs25_design_gust_velocity_eas_m_s, cs25_design_gust_velocity_tas_m_s, cs25_reference_gust_velocity_eas_m_s,
    eas_to_tas_m_s, pratt_walker_delta_n, OneMinusCosine, PrattWalkerInput, PrattWalkerLoad,
};
pub use disturbances::{Disturbances, GUST_CAPACITY};
pub use isa::isa_density_ratio;
pub use turbulence::{AltitudeLaw, Turbulence, TurbulenceFilters, TurbulenceSpec, TurbulenceTuner};

/// Axis of a gust: of a discrete gust, and of a gust input of the model (its column of Q_hG).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GustAxis {
    /// Along `w_m_s` (positive upward). As a model input `w_gust`, the gust angle w_G/V: a
    /// uniform gust of angle a acts as an angle-of-attack increase a.
    Vertical,
    /// Along `v_m_s` (positive to starboard). As a model input `v_gust`, the gust angle v_G/V:
    /// a uniform gust of angle a acts as a sideslip of −a.
    Lateral,
}

impl GustAxis {
    pub const ALL: [GustAxis; 2] = [GustAxis::Vertical, GustAxis::Lateral];

    /// The model input (and case-format column) name: `w_gust`, `v_gust`.
    pub fn name(self) -> &'static str {
        match self {
            GustAxis::Vertical => "w_gust",
            GustAxis::Lateral => "v_gust",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == s)
    }

    /// The direction word of the gust options, `[[gust]]` and the Control op `gust`: `vertical`,
    /// `lateral` (also this enum's serde name).
    pub fn direction(self) -> &'static str {
        match self {
            GustAxis::Vertical => "vertical",
            GustAxis::Lateral => "lateral",
        }
    }

    pub fn from_direction(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.direction() == s)
    }

    /// The gust angle this axis carries, from a gust velocity: w_g/V or v_g/V.
    pub fn angle(self, gust: GustVelocity, airspeed_m_s: f64) -> f64 {
        match self {
            GustAxis::Vertical => gust.w_m_s / airspeed_m_s,
            GustAxis::Lateral => gust.v_m_s / airspeed_m_s,
        }
    }
}

/// One of the three turbulence velocity components.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TurbulenceAxis {
    /// Longitudinal, `u_m_s`.
    U,
    /// Lateral, `v_m_s`.
    V,
    /// Vertical, `w_m_s`.
    W,
}

impl TurbulenceAxis {
    /// The three axes in (u, v, w) order.
    pub const ALL: [TurbulenceAxis; 3] = [TurbulenceAxis::U, TurbulenceAxis::V, TurbulenceAxis::W];

    /// Index in (u, v, w) order.
    pub fn index(self) -> usize {
        match self {
            TurbulenceAxis::U => 0,
            TurbulenceAxis::V => 1,
            TurbulenceAxis::W => 2,
        }
    }
}

/// One value per turbulence axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PerAxis<T> {
    pub u: T,
    pub v: T,
    pub w: T,
}

impl<T: Copy> PerAxis<T> {
    /// The same value on every axis.
    pub fn splat(value: T) -> Self {
        PerAxis { u: value, v: value, w: value }
    }

    /// The value for one axis.
    pub fn get(&self, axis: TurbulenceAxis) -> T {
        match axis {
            TurbulenceAxis::U => self.u,
            TurbulenceAxis::V => self.v,
            TurbulenceAxis::W => self.w,
        }
    }
}

/// Gust velocity of the air mass in stability axes (signs in the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GustVelocity {
    /// Longitudinal, positive forward (lowers the airspeed).
    pub u_m_s: f64,
    /// Lateral, positive to starboard.
    pub v_m_s: f64,
    /// Vertical, positive upward (raises the angle of attack).
    pub w_m_s: f64,
}

impl Add for GustVelocity {
    type Output = GustVelocity;

    fn add(self, rhs: GustVelocity) -> GustVelocity {
        GustVelocity { u_m_s: self.u_m_s + rhs.u_m_s, v_m_s: self.v_m_s + rhs.v_m_s, w_m_s: self.w_m_s + rhs.w_m_s }
    }
}

/// Turbulence level, as the probability-of-exceedance curves of MIL-F-8785C Figure 7 and the
/// wind speed at 20 ft of its low-altitude model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceLevel {
    /// Probability of exceedance 10⁻², W₂₀ = 15 kt.
    Light,
    /// Probability of exceedance 10⁻³, W₂₀ = 30 kt.
    Moderate,
    /// Probability of exceedance 10⁻⁵, W₂₀ = 45 kt.
    Severe,
}

/// Turbulence spectrum form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TurbulenceModel {
    /// Dryden (rational spectrum, realised exactly).
    Dryden,
    /// Von Kármán (realised with the rational approximation in [`shaping`]).
    #[serde(rename = "vonkarman")]
    VonKarman,
}

/// Everything that can be wrong with a disturbance input. Each message is one line naming the
/// offending field or key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DisturbanceError {
    /// A numeric input outside its valid range.
    #[error("{context}: {field} must be {requirement}, got {value}")]
    OutOfRange { context: &'static str, field: &'static str, requirement: &'static str, value: f64 },
    /// The gust schedule has no free slot.
    #[error("disturbances: gust schedule is full (capacity {capacity})")]
    ScheduleFull { capacity: usize },
    /// The aggregate and its turbulence generator disagree on the airspeed.
    #[error("disturbances: airspeed_m_s {airspeed_m_s} differs from the turbulence airspeed_m_s {turbulence_m_s}")]
    AirspeedMismatch { airspeed_m_s: f64, turbulence_m_s: f64 },
    /// The discretisation produced a non-finite matrix.
    #[error("{context}: {message}")]
    Numerical { context: &'static str, message: &'static str },
    /// A spec or config key that is not recognised.
    #[error("{option}: unknown key '{key}' (expected one of: {expected})")]
    UnknownKey { option: &'static str, key: String, expected: &'static str },
    /// A spec key given twice.
    #[error("{option}: key '{key}' given twice")]
    DuplicateKey { option: &'static str, key: String },
    /// A spec or config value that does not parse.
    #[error("{option}: {key} = '{value}' is not {expected}")]
    BadValue { option: &'static str, key: &'static str, value: String, expected: &'static str },
    /// A required key is absent or keys contradict each other.
    #[error("{option}: {message}")]
    Inconsistent { option: &'static str, message: String },
}

/// Gust angles (α_g, β_g) in radians: the small-angle increments of angle of attack and sideslip
/// caused by `gust` at true airspeed `airspeed_m_s`, α_g = w_g / V and β_g = −v_g / V (signs in the
/// module docs). The longitudinal component changes the airspeed, not an angle.
pub fn gust_angles(gust: GustVelocity, airspeed_m_s: f64) -> Result<(f64, f64), DisturbanceError> {
    if !(airspeed_m_s.is_finite() && airspeed_m_s > 0.0) {
        return Err(DisturbanceError::OutOfRange {
            context: "gust_angles",
            field: "airspeed_m_s",
            requirement: "finite and > 0",
            value: airspeed_m_s,
        });
    }
    Ok((gust.w_m_s / airspeed_m_s, -gust.v_m_s / airspeed_m_s))
}

/// `Ok(value)` when `value` is finite and `> 0`, otherwise the range error naming `field`.
fn positive(context: &'static str, field: &'static str, value: f64) -> Result<f64, DisturbanceError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(DisturbanceError::OutOfRange { context, field, requirement: "finite and > 0", value })
    }
}

/// `Ok(value)` when `value` is finite and `>= 0`, otherwise the range error naming `field`.
fn non_negative(context: &'static str, field: &'static str, value: f64) -> Result<f64, DisturbanceError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(DisturbanceError::OutOfRange { context, field, requirement: "finite and >= 0", value })
    }
}

/// `Ok(value)` when `value` is finite, otherwise the range error naming `field`.
fn finite(context: &'static str, field: &'static str, value: f64) -> Result<f64, DisturbanceError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(DisturbanceError::OutOfRange { context, field, requirement: "finite", value })
    }
}

/// `Ok(value)` when `min <= value <= max`, otherwise the range error naming `field` and `requirement`.
fn within(
    context: &'static str,
    field: &'static str,
    requirement: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<f64, DisturbanceError> {
    if value >= min && value <= max {
        Ok(value)
    } else {
        Err(DisturbanceError::OutOfRange { context, field, requirement, value })
    }
}

/// Feet to metres.
const M_PER_FT: f64 = 0.3048;
/// Knots to metres per second.
const M_S_PER_KT: f64 = 1852.0 / 3600.0;

#[cfg(test)]
mod gust_angle_tests {
    use super::*;

    /// An upward gust raises α, a gust toward starboard lowers β (relative wind from the left),
    /// the longitudinal component changes no angle.
    #[test]
    fn gust_angles_follow_the_stated_signs() {
        let gust = GustVelocity { u_m_s: 3.0, v_m_s: 5.0, w_m_s: 5.0 };
        assert_eq!(gust_angles(gust, 50.0).unwrap(), (0.1, -0.1));
        let e = gust_angles(gust, 0.0).unwrap_err();
        assert_eq!(e.to_string(), "gust_angles: airspeed_m_s must be finite and > 0, got 0");
    }
}
