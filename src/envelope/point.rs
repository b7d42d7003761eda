//! A flight condition of a case's envelope: what a user asks for (`V=55,altitude=3000`,
//! `V=55,rho=1.1`, `V=55`) and what it resolves to (V, ρ, Mach, q, altitude).
//!
//! * altitude given: ρ and the speed of sound from the ISA ([`crate::disturbance::isa`]),
//!   Mach = V/a;
//! * ρ given (or neither: the case's ρ): the speed of sound is the case's own, a = V_case /
//!   Mach_case (the temperature of the case's condition), Mach = Mach_case · V / V_case, so the
//!   case's own condition resolves to the case's numbers bit for bit.

use serde::{Deserialize, Serialize};

use super::EnvelopeError;
use crate::disturbance::isa;
use crate::model::FlightCondition;

/// How the air of a point is given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Air {
    /// ISA at this geopotential altitude, m.
    AltitudeM(f64),
    /// This density, kg/m³ (speed of sound: the case's).
    RhoKgM3(f64),
    /// The case's density.
    Case,
}

/// A requested flight condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointSpec {
    pub v_m_s: f64,
    pub air: Air,
}

/// A resolved flight condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    pub v_m_s: f64,
    pub rho_kg_m3: f64,
    pub mach: f64,
    pub q_pa: f64,
    /// ISA altitude, when the point was given by altitude.
    pub altitude_m: Option<f64>,
}

fn positive(field: &'static str, x: f64) -> Result<f64, EnvelopeError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(EnvelopeError::Field { field, message: format!("{x} is not finite and > 0") })
    }
}

/// Checks an altitude against the ISA's range (0 to 20 000 m).
pub fn check_altitude(field: &'static str, h: f64) -> Result<f64, EnvelopeError> {
    if h.is_finite() && (0.0..=isa::ISA_MAX_ALTITUDE_M).contains(&h) {
        Ok(h)
    } else {
        Err(EnvelopeError::Field {
            field,
            message: format!("{h} m is outside the ISA's range 0 to {} m", isa::ISA_MAX_ALTITUDE_M),
        })
    }
}

impl PointSpec {
    /// Parses `V=<m/s>[,altitude=<m>|,rho=<kg/m³>]` (keys also `V_m_s`, `altitude_m`,
    /// `rho_kg_m3`; spaces allowed).
    pub fn parse(s: &str) -> Result<Self, EnvelopeError> {
        let mut v = None;
        let mut air = Air::Case;
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, val) = part.split_once('=').ok_or_else(|| EnvelopeError::Field {
                field: "--at",
                message: format!("'{part}' is not key=value (expected V=<m/s>[,altitude=<m>|,rho=<kg/m3>])"),
            })?;
            let x: f64 = val.trim().parse().map_err(|_| EnvelopeError::Field {
                field: "--at",
                message: format!("{}: '{}' is not a number", k.trim(), val.trim()),
            })?;
            match k.trim() {
                "V" | "v" | "V_m_s" => v = Some(x),
                "altitude" | "altitude_m" | "h" => {
                    if air != Air::Case {
                        return Err(EnvelopeError::Field {
                            field: "--at",
                            message: "give altitude or rho, not both".into(),
                        });
                    }
                    air = Air::AltitudeM(x);
                }
                "rho" | "rho_kg_m3" => {
                    if air != Air::Case {
                        return Err(EnvelopeError::Field {
                            field: "--at",
                            message: "give altitude or rho, not both".into(),
                        });
                    }
                    air = Air::RhoKgM3(x);
                }
                other => {
                    return Err(EnvelopeError::Field {
                        field: "--at",
                        message: format!("unknown key '{other}' (expected V, altitude or rho)"),
                    })
                }
            }
        }
        let v_m_s = v.ok_or_else(|| EnvelopeError::Field { field: "--at", message: format!("'{s}' gives no V") })?;
        let p = PointSpec { v_m_s, air };
        p.validate()?;
        Ok(p)
    }

    /// Checks the numbers (speed > 0, ρ > 0, altitude inside the ISA).
    pub fn validate(&self) -> Result<(), EnvelopeError> {
        positive("V", self.v_m_s)?;
        match self.air {
            Air::AltitudeM(h) => {
                check_altitude("altitude", h)?;
            }
            Air::RhoKgM3(r) => {
                positive("rho", r)?;
            }
            Air::Case => {}
        }
        Ok(())
    }

    /// Resolves against the case's flight condition.
    pub fn resolve(&self, case: &FlightCondition) -> Result<Condition, EnvelopeError> {
        self.validate()?;
        let v = self.v_m_s;
        let (rho, mach, altitude_m) = match self.air {
            Air::AltitudeM(h) => {
                let rho = isa::isa_density_kg_m3(h)
                    .map_err(|e| EnvelopeError::Field { field: "altitude", message: e.to_string() })?;
                let a = isa::isa_speed_of_sound_m_s(h)
                    .map_err(|e| EnvelopeError::Field { field: "altitude", message: e.to_string() })?;
                (rho, v / a, Some(h))
            }
            Air::RhoKgM3(r) => (r, case.mach * (v / case.v), None),
            Air::Case => (case.rho, case.mach * (v / case.v), case.altitude_m),
        };
        Ok(Condition { v_m_s: v, rho_kg_m3: rho, mach, q_pa: 0.5 * rho * v * v, altitude_m })
    }
}

impl std::fmt::Display for PointSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "V={}", self.v_m_s)?;
        match self.air {
            Air::AltitudeM(h) => write!(f, ",altitude={h}"),
            Air::RhoKgM3(r) => write!(f, ",rho={r}"),
            Air::Case => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case_fc() -> FlightCondition {
        FlightCondition {
            v: 50.0,
            rho: 1.225,
            mach: 0.15,
            g: 9.80665,
            alpha0_rad: 0.03,
            theta0_rad: 0.03,
            altitude_m: None,
        }
    }

    #[test]
    fn parses_the_three_forms() {
        assert_eq!(PointSpec::parse("V=55").unwrap(), PointSpec { v_m_s: 55.0, air: Air::Case });
        assert_eq!(
            PointSpec::parse("V=55, altitude=3000").unwrap(),
            PointSpec { v_m_s: 55.0, air: Air::AltitudeM(3000.0) }
        );
        assert_eq!(
            PointSpec::parse("rho_kg_m3=1.1,V_m_s=40").unwrap(),
            PointSpec { v_m_s: 40.0, air: Air::RhoKgM3(1.1) }
        );
    }

    #[test]
    fn the_case_condition_resolves_to_the_case_bit_for_bit() {
        let fc = case_fc();
        let c = PointSpec { v_m_s: 50.0, air: Air::Case }.resolve(&fc).unwrap();
        assert_eq!((c.v_m_s, c.rho_kg_m3, c.mach), (fc.v, fc.rho, fc.mach));
        assert_eq!(c.q_pa, fc.q());
        let c = PointSpec { v_m_s: 50.0, air: Air::RhoKgM3(1.225) }.resolve(&fc).unwrap();
        assert_eq!(c.mach, fc.mach);
    }

    #[test]
    fn altitude_gives_isa_density_and_mach() {
        let c = PointSpec { v_m_s: 100.0, air: Air::AltitudeM(3000.0) }.resolve(&case_fc()).unwrap();
        assert!((c.rho_kg_m3 - 0.90912).abs() < 1e-4);
        assert!((c.mach - 100.0 / 328.58).abs() < 1e-4);
    }

    #[test]
    fn bad_points_name_the_field() {
        let e = |s: &str| PointSpec::parse(s).unwrap_err().to_string();
        assert_eq!(e("V=-3"), "V: -3 is not finite and > 0");
        assert_eq!(e("V=NaN"), "V: NaN is not finite and > 0");
        assert_eq!(e("V=50,rho=0"), "rho: 0 is not finite and > 0");
        assert_eq!(e("V=50,altitude=25000"), "altitude: 25000 m is outside the ISA's range 0 to 20000 m");
        assert_eq!(e("V=50,altitude=-1"), "altitude: -1 m is outside the ISA's range 0 to 20000 m");
        assert_eq!(e("V=50,rho=1,altitude=0"), "--at: give altitude or rho, not both");
        assert_eq!(e("altitude=100"), "--at: 'altitude=100' gives no V");
        assert_eq!(e("V=fast"), "--at: V: 'fast' is not a number");
        assert_eq!(e("speed=3"), "--at: unknown key 'speed' (expected V, altitude or rho)");
    }
}
