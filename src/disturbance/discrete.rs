//! Discrete gusts: the 1 − cos gust profile, the CS-25.341(a) design gust velocity, and the
//! Pratt–Walker gust load factor (Pratt & Walker, NACA Report 1206, 1954) used as the
//! independent estimate of a rigid aircraft's response to a 1 − cos gust.
//!
//! # 1 − cos gust (CS-25.341(a)(2), Hoblit "Gust Loads on Aircraft" ch. 3)
//! A spatial profile U(x) = (U/2)(1 − cos(π x / H)) for 0 ≤ x ≤ 2H and zero elsewhere, where H is
//! the gust gradient (half the gust length) and U the peak velocity. The aircraft reaches the gust
//! at `start_s` and penetrates it at its airspeed V, so x = V (t − start_s). The profile peaks at
//! x = H and integrates to ∫ U(x) dx = U H.
//!
//! # CS-25.341(a) design gust
//! U_ds = U_ref F_g (H / 107 m)^(1/6), 9 m ≤ H ≤ 107 m (30 to 350 ft). U_ref is an **equivalent**
//! airspeed: 17.07 m/s EAS at sea level, reducing linearly to 13.41 m/s EAS at 4572 m (15 000 ft)
//! and then linearly to 6.36 m/s EAS at 18 288 m (60 000 ft). F_g, the flight profile alleviation
//! factor of CS-25.341(a)(6), is the caller's (0 < F_g ≤ 1); [`CS25_F_G_CONSERVATIVE`] = 1 is the
//! conservative choice (no alleviation). The true gust velocity is U_tas = U_eas / √σ with σ the
//! density ratio ([`super::isa`]).
//!
//! # Pratt–Walker gust load factor (NACA Report 1206)
//! Δn = K_g ρ₀ U_de V_e a / (2 W/S) = K_g ρ U V a / (2 W/S) (the EAS form with ρ₀ and the TAS form
//! with the actual density ρ are the same number), with the mass ratio μ_g = 2 (W/S) / (ρ c̄ a g)
//! and the alleviation factor K_g = 0.88 μ_g / (5.3 + μ_g). The formula assumes a rigid aircraft
//! free only to plunge (no pitch, no elastic modes) meeting a 1 − cos gust of gradient H = 12.5 c̄
//! (a gust 25 chords long); K_g folds the plunge response and unsteady lift growth into one factor.

use super::{finite, isa, positive, within, DisturbanceError, GustAxis, GustVelocity};

/// Smallest CS-25.341(a) gust gradient, m (30 ft).
pub const CS25_GRADIENT_MIN_M: f64 = 9.0;
/// Largest CS-25.341(a) gust gradient, m (350 ft); also the reference gradient of U_ds.
pub const CS25_GRADIENT_MAX_M: f64 = 107.0;
/// Highest altitude with a CS-25.341(a) reference gust velocity, m (60 000 ft).
pub const CS25_MAX_ALTITUDE_M: f64 = 18_288.0;
/// The conservative flight profile alleviation factor (no alleviation).
pub const CS25_F_G_CONSERVATIVE: f64 = 1.0;

/// A 1 − cos gust on one axis (profile in the module docs). Built by [`OneMinusCosine::new`],
/// which validates every field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneMinusCosine {
    axis: GustAxis,
    gradient_m: f64,
    amplitude_m_s: f64,
    start_s: f64,
}

impl OneMinusCosine {
    /// A gust of gradient `gradient_m` (H, half the gust length), peak `amplitude_m_s` (U, true
    /// airspeed; negative for a downward or port gust) reached by the aircraft at `start_s`.
    pub fn new(axis: GustAxis, gradient_m: f64, amplitude_m_s: f64, start_s: f64) -> Result<Self, DisturbanceError> {
        Ok(OneMinusCosine {
            axis,
            gradient_m: positive("gust", "gradient_m", gradient_m)?,
            amplitude_m_s: finite("gust", "amplitude_m_s", amplitude_m_s)?,
            start_s: finite("gust", "start_s", start_s)?,
        })
    }

    pub fn axis(&self) -> GustAxis {
        self.axis
    }

    pub fn gradient_m(&self) -> f64 {
        self.gradient_m
    }

    pub fn amplitude_m_s(&self) -> f64 {
        self.amplitude_m_s
    }

    pub fn start_s(&self) -> f64 {
        self.start_s
    }

    /// Time at which an aircraft at `airspeed_m_s` leaves the gust (x = 2H).
    pub fn end_s(&self, airspeed_m_s: f64) -> f64 {
        self.start_s + 2.0 * self.gradient_m / airspeed_m_s
    }

    /// Gust velocity (m/s) met at time `t_s` by an aircraft at `airspeed_m_s`; zero before and
    /// after the gust, and zero for a non-positive or non-finite airspeed (the aircraft never
    /// enters the gust).
    pub fn velocity_m_s(&self, t_s: f64, airspeed_m_s: f64) -> f64 {
        self.velocity_at_m(airspeed_m_s * (t_s - self.start_s))
    }

    /// Gust velocity (m/s) at the distance `x_m` flown into the gust (zero outside 0 ≤ x ≤ 2H
    /// and for a non-finite x).
    pub fn velocity_at_m(&self, x_m: f64) -> f64 {
        if x_m >= 0.0 && x_m <= 2.0 * self.gradient_m {
            0.5 * self.amplitude_m_s * (1.0 - libm::cos(std::f64::consts::PI * x_m / self.gradient_m))
        } else {
            0.0
        }
    }

    /// The gust at `t_s` as a gust velocity on its axis.
    pub fn gust_velocity(&self, t_s: f64, airspeed_m_s: f64) -> GustVelocity {
        self.gust_velocity_at_m(airspeed_m_s * (t_s - self.start_s))
    }

    /// The gust at the distance `x_m` flown into it, as a gust velocity on its axis.
    pub fn gust_velocity_at_m(&self, x_m: f64) -> GustVelocity {
        let value = self.velocity_at_m(x_m);
        match self.axis {
            GustAxis::Vertical => GustVelocity { w_m_s: value, ..GustVelocity::default() },
            GustAxis::Lateral => GustVelocity { v_m_s: value, ..GustVelocity::default() },
        }
    }
}

/// CS-25.341(a)(5) reference gust velocity U_ref, m/s **EAS**, at `altitude_m` (0 to 18 288 m).
pub fn cs25_reference_gust_velocity_eas_m_s(altitude_m: f64) -> Result<f64, DisturbanceError> {
    const BREAK_M: f64 = 4572.0;
    const U_SEA_LEVEL: f64 = 17.07;
    const U_BREAK: f64 = 13.41;
    const U_TOP: f64 = 6.36;
    within("cs25 gust", "altitude_m", "within 0 to 18288 m", altitude_m, 0.0, CS25_MAX_ALTITUDE_M)?;
    Ok(if altitude_m <= BREAK_M {
        U_SEA_LEVEL + (U_BREAK - U_SEA_LEVEL) * altitude_m / BREAK_M
    } else {
        U_BREAK + (U_TOP - U_BREAK) * (altitude_m - BREAK_M) / (CS25_MAX_ALTITUDE_M - BREAK_M)
    })
}

/// CS-25.341(a)(5) design gust velocity U_ds = U_ref F_g (H/107)^(1/6), m/s **EAS**, for the
/// gradient `gradient_m` (9 to 107 m) and the flight profile alleviation factor `f_g` (0 < F_g ≤ 1;
/// [`CS25_F_G_CONSERVATIVE`] when in doubt).
pub fn cs25_design_gust_velocity_eas_m_s(altitude_m: f64, gradient_m: f64, f_g: f64) -> Result<f64, DisturbanceError> {
    let u_ref = cs25_reference_gust_velocity_eas_m_s(altitude_m)?;
    within("cs25 gust", "gradient_m", "within 9 to 107 m", gradient_m, CS25_GRADIENT_MIN_M, CS25_GRADIENT_MAX_M)?;
    if !(f_g > 0.0 && f_g <= 1.0) {
        return Err(DisturbanceError::OutOfRange {
            context: "cs25 gust",
            field: "f_g",
            requirement: "within (0, 1]",
            value: f_g,
        });
    }
    Ok(u_ref * f_g * libm::pow(gradient_m / CS25_GRADIENT_MAX_M, 1.0 / 6.0))
}

/// The CS-25 design gust velocity as a **true** airspeed, U_eas / √σ with the ISA density ratio at
/// `altitude_m`.
pub fn cs25_design_gust_velocity_tas_m_s(altitude_m: f64, gradient_m: f64, f_g: f64) -> Result<f64, DisturbanceError> {
    let eas = cs25_design_gust_velocity_eas_m_s(altitude_m, gradient_m, f_g)?;
    eas_to_tas_m_s(eas, isa::isa_density_ratio(altitude_m)?)
}

/// True airspeed from equivalent airspeed, V_tas = V_eas / √σ, for the density ratio σ = ρ/ρ₀.
pub fn eas_to_tas_m_s(eas_m_s: f64, density_ratio: f64) -> Result<f64, DisturbanceError> {
    finite("eas_to_tas", "eas_m_s", eas_m_s)?;
    Ok(eas_m_s / positive("eas_to_tas", "density_ratio", density_ratio)?.sqrt())
}

/// Inputs of the Pratt–Walker gust load factor, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrattWalkerInput {
    /// Wing loading W/S, N/m².
    pub wing_loading_n_m2: f64,
    /// Air density ρ at the flight condition, kg/m³.
    pub density_kg_m3: f64,
    /// Mean geometric chord c̄, m.
    pub mean_chord_m: f64,
    /// Aircraft lift-curve slope a, per radian.
    pub lift_curve_slope_per_rad: f64,
    /// True airspeed V, m/s.
    pub airspeed_m_s: f64,
    /// True peak (derived) gust velocity U, m/s; its sign carries to Δn.
    pub gust_velocity_m_s: f64,
    /// Gravitational acceleration g, m/s².
    pub g_m_s2: f64,
}

/// Result of the Pratt–Walker formula.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrattWalkerLoad {
    /// Incremental load factor Δn (dimensionless, in g).
    pub delta_n: f64,
    /// Mass ratio μ_g.
    pub mass_ratio: f64,
    /// Gust alleviation factor K_g.
    pub alleviation_factor: f64,
}

/// Pratt–Walker incremental load factor of a rigid aircraft in plunge meeting a 1 − cos gust of
/// gradient 12.5 c̄ (formula in the module docs).
pub fn pratt_walker_delta_n(input: &PrattWalkerInput) -> Result<PrattWalkerLoad, DisturbanceError> {
    const CONTEXT: &str = "pratt_walker";
    let wing_loading = positive(CONTEXT, "wing_loading_n_m2", input.wing_loading_n_m2)?;
    let rho = positive(CONTEXT, "density_kg_m3", input.density_kg_m3)?;
    let chord = positive(CONTEXT, "mean_chord_m", input.mean_chord_m)?;
    let slope = positive(CONTEXT, "lift_curve_slope_per_rad", input.lift_curve_slope_per_rad)?;
    let airspeed = positive(CONTEXT, "airspeed_m_s", input.airspeed_m_s)?;
    let gust = finite(CONTEXT, "gust_velocity_m_s", input.gust_velocity_m_s)?;
    let g = positive(CONTEXT, "g_m_s2", input.g_m_s2)?;
    let mass_ratio = 2.0 * wing_loading / (rho * chord * slope * g);
    let alleviation_factor = 0.88 * mass_ratio / (5.3 + mass_ratio);
    let delta_n = alleviation_factor * rho * gust * airspeed * slope / (2.0 * wing_loading);
    Ok(PrattWalkerLoad { delta_n, mass_ratio, alleviation_factor })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gust() -> OneMinusCosine {
        OneMinusCosine::new(GustAxis::Vertical, 50.0, 10.0, 1.0).unwrap()
    }

    #[test]
    fn one_minus_cosine_peaks_at_h_and_is_zero_at_its_ends() {
        let (g, v) = (gust(), 100.0);
        // x = H at t = 1.5 s, x = 0 at t = 1, x = 2H at t = 2. The profile is evaluated through
        // cos(π x/H) with x a rounded product, so values are exact to a few ulps of U.
        assert!((g.velocity_m_s(1.5, v) - 10.0).abs() < 1e-12);
        assert_eq!(g.velocity_m_s(1.0, v), 0.0);
        assert!(g.velocity_m_s(2.0, v).abs() < 1e-12);
        assert_eq!(g.velocity_m_s(0.999, v), 0.0);
        assert_eq!(g.velocity_m_s(2.001, v), 0.0);
        assert_eq!(g.end_s(v), 2.0);
        assert_eq!(g.gust_velocity(1.5, v).u_m_s, 0.0);
        assert!((g.gust_velocity(1.5, v).w_m_s - 10.0).abs() < 1e-12);
        let lateral = OneMinusCosine::new(GustAxis::Lateral, 50.0, 10.0, 1.0).unwrap();
        assert!((lateral.gust_velocity(1.5, v).v_m_s - 10.0).abs() < 1e-12);
        assert_eq!(g.velocity_m_s(1.5, 0.0), 0.0);
        assert_eq!(g.velocity_m_s(1.5, f64::NAN), 0.0);
    }

    /// ∫₀^{2H} (U/2)(1 − cos(πx/H)) dx = U H in closed form. Simpson's rule on 2000 intervals is
    /// exact to ~1e-12 relative for this smooth periodic integrand.
    #[test]
    fn one_minus_cosine_integrates_to_u_times_h() {
        let (g, v) = (gust(), 100.0);
        let n = 2000;
        let dx = 2.0 * g.gradient_m() / n as f64;
        let mut sum = 0.0;
        for i in 0..=n {
            let x = i as f64 * dx;
            let weight = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            sum += weight * g.velocity_m_s(g.start_s() + x / v, v);
        }
        let integral = sum * dx / 3.0;
        let closed_form = g.amplitude_m_s() * g.gradient_m();
        assert!((integral - closed_form).abs() < 1e-9 * closed_form, "{integral} vs {closed_form}");
    }

    #[test]
    fn bad_gust_fields_are_named() {
        let e = OneMinusCosine::new(GustAxis::Vertical, 0.0, 10.0, 0.0).unwrap_err();
        assert_eq!(e.to_string(), "gust: gradient_m must be finite and > 0, got 0");
        let e = OneMinusCosine::new(GustAxis::Vertical, 10.0, f64::INFINITY, 0.0).unwrap_err();
        assert_eq!(e.to_string(), "gust: amplitude_m_s must be finite, got inf");
    }

    /// The CS-25.341(a)(5) numbers themselves: U_ref 17.07 m/s at sea level, 13.41 m/s at
    /// 4572 m and 6.36 m/s at 18 288 m; U_ds at H = 107 m is U_ref; U_ds at H = 9 m is
    /// 17.07 (9/107)^(1/6) = 11.2991 m/s. Only rounding separates the values (1e-12).
    #[test]
    fn cs25_design_gust_numbers() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(cs25_design_gust_velocity_eas_m_s(0.0, 107.0, 1.0).unwrap(), 17.07));
        assert!(close(cs25_design_gust_velocity_eas_m_s(4572.0, 107.0, 1.0).unwrap(), 13.41));
        assert!(close(cs25_reference_gust_velocity_eas_m_s(18_288.0).unwrap(), 6.36));
        assert!(close(cs25_reference_gust_velocity_eas_m_s(2286.0).unwrap(), 0.5 * (17.07 + 13.41)));
        let h9 = cs25_design_gust_velocity_eas_m_s(0.0, 9.0, 1.0).unwrap();
        assert!(close(h9, 17.07 * (9.0f64 / 107.0).powf(1.0 / 6.0)));
        assert!((h9 - 11.2991).abs() < 1e-4);
        assert!(close(cs25_design_gust_velocity_eas_m_s(0.0, 107.0, 0.5).unwrap(), 8.535));
        let sigma = isa::isa_density_ratio(3000.0).unwrap();
        let tas = cs25_design_gust_velocity_tas_m_s(3000.0, 107.0, 1.0).unwrap();
        assert!(close(tas, cs25_reference_gust_velocity_eas_m_s(3000.0).unwrap() / sigma.sqrt()));
    }

    #[test]
    fn cs25_limits_are_errors() {
        let e = cs25_design_gust_velocity_eas_m_s(0.0, 8.0, 1.0).unwrap_err();
        assert_eq!(e.to_string(), "cs25 gust: gradient_m must be within 9 to 107 m, got 8");
        assert!(cs25_design_gust_velocity_eas_m_s(0.0, 108.0, 1.0).is_err());
        assert!(cs25_design_gust_velocity_eas_m_s(20_000.0, 50.0, 1.0).is_err());
        let e = cs25_design_gust_velocity_eas_m_s(0.0, 50.0, 0.0).unwrap_err();
        assert_eq!(e.to_string(), "cs25 gust: f_g must be within (0, 1], got 0");
        assert!(eas_to_tas_m_s(10.0, 0.0).is_err());
    }

    /// Hand computation: W/S = 4000 N/m², ρ = 1.225 kg/m³, c̄ = 3 m, a = 5 /rad, V = 100 m/s,
    /// U = 10 m/s, g = 9.80665 m/s². μ_g = 8000 / (1.225·3·5·9.80665) = 8000 / 180.197 = 44.3958;
    /// K_g = 0.88·44.3958 / 49.6958 = 0.786149; Δn = 0.786149 · 1.225·10·100·5 / 8000 =
    /// 0.786149 · 0.765625 = 0.601895. Six significant figures by hand, hence 1e-6.
    #[test]
    fn pratt_walker_hand_example() {
        let input = PrattWalkerInput {
            wing_loading_n_m2: 4000.0,
            density_kg_m3: 1.225,
            mean_chord_m: 3.0,
            lift_curve_slope_per_rad: 5.0,
            airspeed_m_s: 100.0,
            gust_velocity_m_s: 10.0,
            g_m_s2: 9.80665,
        };
        let load = pratt_walker_delta_n(&input).unwrap();
        assert!((load.mass_ratio - 44.3958).abs() < 1e-4);
        assert!((load.alleviation_factor - 0.786149).abs() < 1e-6);
        assert!((load.delta_n - 0.601895).abs() < 1e-6);
        let down = pratt_walker_delta_n(&PrattWalkerInput { gust_velocity_m_s: -10.0, ..input }).unwrap();
        assert_eq!(down.delta_n, -load.delta_n);
        let e = pratt_walker_delta_n(&PrattWalkerInput { mean_chord_m: -1.0, ..input }).unwrap_err();
        assert_eq!(e.to_string(), "pratt_walker: mean_chord_m must be finite and > 0, got -1");
    }
}
