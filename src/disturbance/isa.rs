//! The ICAO Standard Atmosphere (ISO 2533) for the troposphere and the lower stratosphere, 0 to
//! 20 000 m geopotential altitude: density ratio σ = ρ/ρ₀ (the CS-25.341(a) design gusts are
//! equivalent airspeeds), density, temperature and speed of sound (a flight condition given by
//! altitude: ρ and Mach = V/a), and the static pressure p = ρ R T (a barometer).
//!
//! Troposphere (h ≤ 11 000 m): T = T₀ − L h, σ = (T/T₀)^(g₀/(R L) − 1).
//! Lower stratosphere (11 000 m < h ≤ 20 000 m): T = 216.65 K, σ = σ₁₁ exp(−g₀ (h − 11 000)/(R T)).
//! Speed of sound a = √(γ R T), γ = 1.4.

use super::{within, DisturbanceError};

/// Sea-level temperature, K.
const T0_K: f64 = 288.15;
/// Tropospheric lapse rate, K/m.
const LAPSE_K_M: f64 = 0.0065;
/// Standard gravity, m/s².
const G0_M_S2: f64 = 9.80665;
/// Specific gas constant of dry air, J/(kg K).
const R_J_KG_K: f64 = 287.05287;
/// Tropopause altitude, m.
const TROPOPAUSE_M: f64 = 11_000.0;
/// Top of the lower stratosphere (the upper limit of this model), m.
pub const ISA_MAX_ALTITUDE_M: f64 = 20_000.0;

/// Sea-level density ρ₀, kg/m³.
pub const ISA_RHO0_KG_M3: f64 = 1.225;
/// Ratio of specific heats of air.
const GAMMA_AIR: f64 = 1.4;

/// ISA temperature at geopotential altitude `altitude_m` (0 to 20 000 m), K.
pub fn isa_temperature_k(altitude_m: f64) -> Result<f64, DisturbanceError> {
    within("isa", "altitude_m", "within 0 to 20000 m", altitude_m, 0.0, ISA_MAX_ALTITUDE_M)?;
    Ok(T0_K - LAPSE_K_M * altitude_m.min(TROPOPAUSE_M))
}

/// ISA speed of sound √(γ R T) at `altitude_m`, m/s.
pub fn isa_speed_of_sound_m_s(altitude_m: f64) -> Result<f64, DisturbanceError> {
    Ok((GAMMA_AIR * R_J_KG_K * isa_temperature_k(altitude_m)?).sqrt())
}

/// ISA density ρ₀ σ at `altitude_m`, kg/m³.
pub fn isa_density_kg_m3(altitude_m: f64) -> Result<f64, DisturbanceError> {
    Ok(ISA_RHO0_KG_M3 * isa_density_ratio(altitude_m)?)
}

/// ISA static pressure p = ρ R T at `altitude_m`, Pa (101 325 Pa at sea level).
pub fn isa_pressure_pa(altitude_m: f64) -> Result<f64, DisturbanceError> {
    Ok(isa_density_kg_m3(altitude_m)? * R_J_KG_K * isa_temperature_k(altitude_m)?)
}

/// The ISA altitude of density `rho_kg_m3` (bisection to 1e-9 m; None outside 0 to 20 000 m).
pub fn isa_altitude_for_density_m(rho_kg_m3: f64) -> Option<f64> {
    let f = |h: f64| isa_density_kg_m3(h).unwrap_or(f64::NAN);
    if !(rho_kg_m3 <= f(0.0) && rho_kg_m3 >= f(ISA_MAX_ALTITUDE_M)) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, ISA_MAX_ALTITUDE_M);
    while hi - lo > 1e-9 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > rho_kg_m3 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// ISA density ratio σ = ρ/ρ₀ at geopotential altitude `altitude_m` (0 to 20 000 m).
pub fn isa_density_ratio(altitude_m: f64) -> Result<f64, DisturbanceError> {
    within("isa", "altitude_m", "within 0 to 20000 m", altitude_m, 0.0, ISA_MAX_ALTITUDE_M)?;
    let exponent = G0_M_S2 / (R_J_KG_K * LAPSE_K_M) - 1.0;
    let troposphere = |h: f64| libm::pow((T0_K - LAPSE_K_M * h) / T0_K, exponent);
    if altitude_m <= TROPOPAUSE_M {
        return Ok(troposphere(altitude_m));
    }
    let t_tropopause_k = T0_K - LAPSE_K_M * TROPOPAUSE_M;
    Ok(troposphere(TROPOPAUSE_M) * libm::exp(-G0_M_S2 * (altitude_m - TROPOPAUSE_M) / (R_J_KG_K * t_tropopause_k)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ISA table values of σ (ISO 2533): 0.74214 at 3000 m, 0.29708 at 11 000 m, 0.07187 at
    /// 20 000 m; the table gives 5 digits, hence the 1e-5 tolerance.
    /// p = ρ R T against the ISA tables: 101 325 Pa at sea level, 22 632 Pa at the tropopause
    /// (ISO 2533, to the table's 5 digits).
    #[test]
    fn pressure_is_the_standard_atmosphere() {
        assert!((isa_pressure_pa(0.0).unwrap() - 101_325.0).abs() < 0.01);
        assert!((isa_pressure_pa(11_000.0).unwrap() / 22_632.0 - 1.0).abs() < 5e-5);
        assert!(isa_pressure_pa(-1.0).is_err());
    }

    #[test]
    fn density_ratio_matches_the_isa_table() {
        assert_eq!(isa_density_ratio(0.0).unwrap(), 1.0);
        for (h, sigma) in [(3000.0, 0.74214), (11_000.0, 0.29708), (20_000.0, 0.07187)] {
            let got = isa_density_ratio(h).unwrap();
            assert!((got - sigma).abs() < 1e-5, "h = {h}: {got} vs {sigma}");
        }
    }

    /// ISO 2533 table values: T = 268.65 K and a = 328.58 m/s at 3000 m, 216.65 K and
    /// 295.07 m/s from 11 000 m; a₀ = 340.29 m/s; ρ = 0.90912 kg/m³ at 3000 m; the table gives 5
    /// digits.
    #[test]
    fn temperature_and_speed_of_sound_match_the_isa_table() {
        assert_eq!(isa_temperature_k(0.0).unwrap(), 288.15);
        assert!((isa_speed_of_sound_m_s(0.0).unwrap() - 340.294).abs() < 1e-3);
        assert!((isa_temperature_k(3000.0).unwrap() - 268.65).abs() < 1e-9);
        assert!((isa_speed_of_sound_m_s(3000.0).unwrap() - 328.58).abs() < 1e-2);
        for h in [11_000.0, 15_000.0, 20_000.0] {
            assert!((isa_temperature_k(h).unwrap() - 216.65).abs() < 1e-9);
            assert!((isa_speed_of_sound_m_s(h).unwrap() - 295.07).abs() < 1e-2);
        }
        assert!((isa_density_kg_m3(3000.0).unwrap() - 0.90912).abs() < 1e-4);
        assert!(isa_speed_of_sound_m_s(-5.0).is_err());
    }

    #[test]
    fn altitude_outside_the_model_is_an_error() {
        let e = isa_density_ratio(20_001.0).unwrap_err();
        assert_eq!(e.to_string(), "isa: altitude_m must be within 0 to 20000 m, got 20001");
        assert!(isa_density_ratio(-1.0).is_err());
        assert!(isa_density_ratio(f64::NAN).is_err());
    }
}
