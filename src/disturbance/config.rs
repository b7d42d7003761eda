//! Disturbance inputs as a user writes them: the compact command-line specs and the TOML
//! configuration, both turned into the validated types of this module.
//!
//! # Command line
//! * `--gust 1-cos:axis=vertical,H=50,U=10,t0=1`: a 1 − cos gust with gradient H (m), peak U
//!   (m/s true airspeed) starting at t0 (s). `axis` is `vertical` (default) or `lateral`, `t0`
//!   defaults to 0. `U=cs25,alt=3000[,Fg=1]` takes the CS-25.341(a) design gust at `alt` (m),
//!   converted from EAS to TAS with the ISA density ratio; `Fg` defaults to 1 (conservative).
//! * `--turbulence dryden:level=moderate,alt=300,seed=7`: MIL-F-8785C intensities and scale
//!   lengths at `alt` (m above ground); or `dryden:sigma=1.5,L=533,seed=7` with σ (m/s) and L (m)
//!   for all axes, overridden per axis by `sigma_u`, `sigma_v`, `sigma_w`, `L_u`, `L_v`, `L_w`.
//!   `vonkarman:` takes the same keys. `seed` defaults to 0, `axes` (letters of `uvw`) to all.
//!
//! # TOML
//! ```toml
//! [turbulence]
//! model = "dryden"          # or "vonkarman"
//! level = "moderate"        # with altitude_m; or sigma_m_s / sigma_w_m_s, scale_length_m / ...
//! altitude_m = 300
//! seed = 7
//!
//! [[gust]]
//! kind = "1-cos"
//! axis = "vertical"
//! gradient_m = 50
//! amplitude_m_s = 10        # or cs25_altitude_m = 3000 (and optionally f_g = 1)
//! start_s = 1
//! ```

use serde::Deserialize;

use super::discrete::{cs25_design_gust_velocity_tas_m_s, CS25_F_G_CONSERVATIVE};
use super::milspec::milspec_turbulence;
use super::{
    DisturbanceError, Disturbances, GustAxis, OneMinusCosine, PerAxis, Turbulence, TurbulenceLevel, TurbulenceModel,
    TurbulenceSpec,
};

/// Kind of discrete gust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum GustKind {
    #[serde(rename = "1-cos")]
    OneMinusCosine,
}

fn vertical() -> GustAxis {
    GustAxis::Vertical
}

/// A `[[gust]]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustConfig {
    pub kind: GustKind,
    #[serde(default = "vertical")]
    pub axis: GustAxis,
    pub gradient_m: f64,
    /// Peak, m/s true airspeed; or give `cs25_altitude_m`.
    #[serde(default)]
    pub amplitude_m_s: Option<f64>,
    /// Altitude of the CS-25.341(a) design gust, m.
    #[serde(default)]
    pub cs25_altitude_m: Option<f64>,
    /// CS-25 flight profile alleviation factor (default 1, conservative).
    #[serde(default)]
    pub f_g: Option<f64>,
    #[serde(default)]
    pub start_s: f64,
}

impl GustConfig {
    /// The validated gust.
    pub fn to_gust(&self) -> Result<OneMinusCosine, DisturbanceError> {
        let inconsistent = |message: &str| DisturbanceError::Inconsistent { option: "gust", message: message.into() };
        let amplitude_m_s = match (self.amplitude_m_s, self.cs25_altitude_m) {
            (Some(u), None) if self.f_g.is_none() => u,
            (Some(_), None) => return Err(inconsistent("f_g only applies with cs25_altitude_m")),
            (None, Some(altitude_m)) => cs25_design_gust_velocity_tas_m_s(
                altitude_m,
                self.gradient_m,
                self.f_g.unwrap_or(CS25_F_G_CONSERVATIVE),
            )?,
            _ => return Err(inconsistent("give either amplitude_m_s or cs25_altitude_m")),
        };
        OneMinusCosine::new(self.axis, self.gradient_m, amplitude_m_s, self.start_s)
    }
}

/// A `[turbulence]` table: the model with either `level` and `altitude_m` or intensities and
/// scale lengths (common, per axis, or both: the per-axis value wins).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurbulenceConfig {
    pub model: TurbulenceModel,
    pub level: Option<TurbulenceLevel>,
    pub altitude_m: Option<f64>,
    pub sigma_m_s: Option<f64>,
    pub sigma_u_m_s: Option<f64>,
    pub sigma_v_m_s: Option<f64>,
    pub sigma_w_m_s: Option<f64>,
    pub scale_length_m: Option<f64>,
    pub scale_length_u_m: Option<f64>,
    pub scale_length_v_m: Option<f64>,
    pub scale_length_w_m: Option<f64>,
    #[serde(default)]
    pub seed: u64,
    /// Enabled axes as letters of `uvw` (default all).
    pub axes: Option<String>,
}

/// How one front end names the turbulence keys in its messages.
struct TurbulenceNames {
    option: &'static str,
    level: &'static str,
    altitude: &'static str,
    sigma: &'static str,
    sigma_axis: [&'static str; 3],
    scale: &'static str,
    scale_axis: [&'static str; 3],
}

const TOML_NAMES: TurbulenceNames = TurbulenceNames {
    option: "turbulence",
    level: "level",
    altitude: "altitude_m",
    sigma: "sigma_m_s",
    sigma_axis: ["sigma_u_m_s", "sigma_v_m_s", "sigma_w_m_s"],
    scale: "scale_length_m",
    scale_axis: ["scale_length_u_m", "scale_length_v_m", "scale_length_w_m"],
};

const CLI_NAMES: TurbulenceNames = TurbulenceNames {
    option: "--turbulence",
    level: "level",
    altitude: "alt",
    sigma: "sigma",
    sigma_axis: ["sigma_u", "sigma_v", "sigma_w"],
    scale: "L",
    scale_axis: ["L_u", "L_v", "L_w"],
};

impl TurbulenceConfig {
    /// The validated turbulence spec for an aircraft at `airspeed_m_s`.
    pub fn to_spec(&self, airspeed_m_s: f64) -> Result<TurbulenceSpec, DisturbanceError> {
        self.resolve(&TOML_NAMES, airspeed_m_s)
    }

    /// The generator at `airspeed_m_s`, stepped every `dt_s`; with `level` and `altitude_m` its
    /// intensities and scale lengths follow the flight condition's altitude
    /// ([`Turbulence::follow_altitude`]).
    pub fn build(&self, airspeed_m_s: f64, dt_s: f64) -> Result<Turbulence, DisturbanceError> {
        self.generator(&TOML_NAMES, airspeed_m_s, dt_s)
    }

    fn generator(&self, names: &TurbulenceNames, airspeed_m_s: f64, dt_s: f64) -> Result<Turbulence, DisturbanceError> {
        let mut t = Turbulence::new(self.resolve(names, airspeed_m_s)?, dt_s)?;
        if let (Some(level), Some(altitude_m)) = (self.level, self.altitude_m) {
            t.follow_altitude(level, altitude_m);
        }
        Ok(t)
    }

    fn resolve(&self, names: &TurbulenceNames, airspeed_m_s: f64) -> Result<TurbulenceSpec, DisturbanceError> {
        let option = names.option;
        let inconsistent = |message: String| DisturbanceError::Inconsistent { option, message };
        let sigma_axis = [self.sigma_u_m_s, self.sigma_v_m_s, self.sigma_w_m_s];
        let scale_axis = [self.scale_length_u_m, self.scale_length_v_m, self.scale_length_w_m];
        let explicit =
            sigma_axis.iter().chain(&scale_axis).chain([&self.sigma_m_s, &self.scale_length_m]).any(Option::is_some);
        if explicit && (self.level.is_some() || self.altitude_m.is_some()) {
            return Err(inconsistent(format!(
                "give either {} and {}, or {} and {}, not both",
                names.level, names.altitude, names.sigma, names.scale
            )));
        }
        let (sigma_m_s, scale_length_m) = match (self.level, self.altitude_m) {
            (Some(level), Some(altitude_m)) => {
                let p = milspec_turbulence(self.model, level, altitude_m)?;
                (p.sigma_m_s, p.scale_length_m)
            }
            (Some(_), None) => return Err(inconsistent(format!("{} needs {}", names.level, names.altitude))),
            (None, Some(_)) => return Err(inconsistent(format!("{} needs {}", names.altitude, names.level))),
            (None, None) if !explicit => {
                return Err(inconsistent(format!(
                    "give {} and {}, or {} and {}",
                    names.level, names.altitude, names.sigma, names.scale
                )))
            }
            (None, None) => {
                let pick =
                    |per_axis: [Option<f64>; 3], common: Option<f64>, axis_names: [&str; 3], common_name: &str| {
                        let mut out = [0.0; 3];
                        for i in 0..3 {
                            out[i] = per_axis[i].or(common).ok_or_else(|| {
                                inconsistent(format!("missing {} (or {} for all axes)", axis_names[i], common_name))
                            })?;
                        }
                        Ok::<_, DisturbanceError>(PerAxis { u: out[0], v: out[1], w: out[2] })
                    };
                (
                    pick(sigma_axis, self.sigma_m_s, names.sigma_axis, names.sigma)?,
                    pick(scale_axis, self.scale_length_m, names.scale_axis, names.scale)?,
                )
            }
        };
        let axes = match &self.axes {
            None => PerAxis::splat(true),
            Some(letters) => parse_axes(letters).ok_or_else(|| DisturbanceError::BadValue {
                option,
                key: "axes",
                value: letters.clone(),
                expected: "a set of the letters u, v, w",
            })?,
        };
        let spec = TurbulenceSpec { model: self.model, sigma_m_s, scale_length_m, airspeed_m_s, seed: self.seed, axes };
        spec.validate()?;
        Ok(spec)
    }
}

/// `uvw`, `w`, `uw`, ...: each letter at most once, at least one.
fn parse_axes(letters: &str) -> Option<PerAxis<bool>> {
    let mut axes = PerAxis::splat(false);
    for c in letters.chars() {
        let slot = match c {
            'u' => &mut axes.u,
            'v' => &mut axes.v,
            'w' => &mut axes.w,
            _ => return None,
        };
        if *slot {
            return None;
        }
        *slot = true;
    }
    (axes.u || axes.v || axes.w).then_some(axes)
}

/// A plant's disturbance configuration: `[turbulence]` and `[[gust]]`.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceConfig {
    pub turbulence: Option<TurbulenceConfig>,
    #[serde(default)]
    pub gust: Vec<GustConfig>,
}

impl DisturbanceConfig {
    /// The disturbances for an aircraft at `airspeed_m_s`, stepped every `dt_s`.
    pub fn build(&self, airspeed_m_s: f64, dt_s: f64) -> Result<Disturbances, DisturbanceError> {
        let turbulence = match &self.turbulence {
            Some(t) => Some(t.build(airspeed_m_s, dt_s)?),
            None => None,
        };
        let mut disturbances = Disturbances::new(airspeed_m_s, turbulence)?;
        for gust in &self.gust {
            disturbances.schedule_gust(gust.to_gust()?)?;
        }
        Ok(disturbances)
    }
}

const GUST_KEYS: [&str; 6] = ["axis", "H", "U", "t0", "alt", "Fg"];
const GUST_EXPECTED: &str = "axis, H, U, t0, alt, Fg";
const TURBULENCE_KEYS: [&str; 12] =
    ["level", "alt", "sigma", "sigma_u", "sigma_v", "sigma_w", "L", "L_u", "L_v", "L_w", "seed", "axes"];
const TURBULENCE_EXPECTED: &str = "level, alt, sigma, sigma_u, sigma_v, sigma_w, L, L_u, L_v, L_w, seed, axes";

/// Splits `kind:key=value,...` into the kind and the values of `keys` (by position).
fn split_spec<'a, const N: usize>(
    option: &'static str,
    spec: &'a str,
    keys: [&'static str; N],
    expected: &'static str,
) -> Result<(&'a str, [Option<&'a str>; N]), DisturbanceError> {
    let (kind, body) = spec.split_once(':').unwrap_or((spec, ""));
    let mut values = [None; N];
    for item in body.split(',').map(str::trim).filter(|item| !item.is_empty()) {
        let (key, value) = item
            .split_once('=')
            .map(|(k, v)| (k.trim(), v.trim()))
            .ok_or_else(|| DisturbanceError::Inconsistent { option, message: format!("'{item}' is not key=value") })?;
        let index = keys.iter().position(|k| *k == key).ok_or_else(|| DisturbanceError::UnknownKey {
            option,
            key: key.to_string(),
            expected,
        })?;
        if values[index].replace(value).is_some() {
            return Err(DisturbanceError::DuplicateKey { option, key: key.to_string() });
        }
    }
    Ok((kind.trim(), values))
}

fn number(option: &'static str, key: &'static str, value: &str) -> Result<f64, DisturbanceError> {
    value.parse().map_err(|_| DisturbanceError::BadValue {
        option,
        key,
        value: value.to_string(),
        expected: "a number",
    })
}

fn optional_number(
    option: &'static str,
    key: &'static str,
    value: Option<&str>,
) -> Result<Option<f64>, DisturbanceError> {
    value.map(|v| number(option, key, v)).transpose()
}

/// Parses a `--gust` spec (format in the module docs).
pub fn parse_gust_spec(spec: &str) -> Result<OneMinusCosine, DisturbanceError> {
    const OPTION: &str = "--gust";
    let (kind, [axis, h, u, t0, alt, f_g]) = split_spec(OPTION, spec, GUST_KEYS, GUST_EXPECTED)?;
    if kind != "1-cos" {
        return Err(DisturbanceError::BadValue {
            option: OPTION,
            key: "kind",
            value: kind.to_string(),
            expected: "one of: 1-cos",
        });
    }
    let inconsistent = |message: &str| DisturbanceError::Inconsistent { option: OPTION, message: message.into() };
    let axis = match axis.map(|a| (a, GustAxis::from_direction(a))) {
        None => GustAxis::Vertical,
        Some((_, Some(a))) => a,
        Some((other, None)) => {
            return Err(DisturbanceError::BadValue {
                option: OPTION,
                key: "axis",
                value: other.to_string(),
                expected: "one of: vertical, lateral",
            })
        }
    };
    let gradient_m = number(OPTION, "H", h.ok_or_else(|| inconsistent("missing H"))?)?;
    let start_s = optional_number(OPTION, "t0", t0)?.unwrap_or(0.0);
    let amplitude_m_s = match u.ok_or_else(|| inconsistent("missing U"))? {
        "cs25" => {
            let altitude_m = number(OPTION, "alt", alt.ok_or_else(|| inconsistent("U=cs25 needs alt"))?)?;
            let f_g = optional_number(OPTION, "Fg", f_g)?.unwrap_or(CS25_F_G_CONSERVATIVE);
            cs25_design_gust_velocity_tas_m_s(altitude_m, gradient_m, f_g)?
        }
        value if alt.is_none() && f_g.is_none() => number(OPTION, "U", value)?,
        _ => return Err(inconsistent("alt and Fg only apply with U=cs25")),
    };
    OneMinusCosine::new(axis, gradient_m, amplitude_m_s, start_s)
}

impl std::str::FromStr for OneMinusCosine {
    type Err = DisturbanceError;

    /// The `--gust` spec format of [`parse_gust_spec`].
    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        parse_gust_spec(spec)
    }
}

/// Parses and validates a `--turbulence` spec (format in the module docs) for an aircraft at
/// `airspeed_m_s`.
pub fn parse_turbulence_spec(spec: &str, airspeed_m_s: f64) -> Result<TurbulenceSpec, DisturbanceError> {
    turbulence_config(spec)?.resolve(&CLI_NAMES, airspeed_m_s)
}

/// The generator of a `--turbulence` spec at `airspeed_m_s`, stepped every `dt_s`; with `level`
/// and `alt` its intensities and scale lengths follow the flight condition's altitude
/// ([`Turbulence::follow_altitude`]).
pub fn parse_turbulence(spec: &str, airspeed_m_s: f64, dt_s: f64) -> Result<Turbulence, DisturbanceError> {
    turbulence_config(spec)?.generator(&CLI_NAMES, airspeed_m_s, dt_s)
}

/// A `--turbulence` spec as the configuration it stands for.
fn turbulence_config(spec: &str) -> Result<TurbulenceConfig, DisturbanceError> {
    const OPTION: &str = "--turbulence";
    let (kind, [level, alt, sigma, sigma_u, sigma_v, sigma_w, l, l_u, l_v, l_w, seed, axes]) =
        split_spec(OPTION, spec, TURBULENCE_KEYS, TURBULENCE_EXPECTED)?;
    let model = match kind {
        "dryden" => TurbulenceModel::Dryden,
        "vonkarman" => TurbulenceModel::VonKarman,
        other => {
            return Err(DisturbanceError::BadValue {
                option: OPTION,
                key: "model",
                value: other.to_string(),
                expected: "one of: dryden, vonkarman",
            })
        }
    };
    let level = match level {
        None => None,
        Some("light") => Some(TurbulenceLevel::Light),
        Some("moderate") => Some(TurbulenceLevel::Moderate),
        Some("severe") => Some(TurbulenceLevel::Severe),
        Some(other) => {
            return Err(DisturbanceError::BadValue {
                option: OPTION,
                key: "level",
                value: other.to_string(),
                expected: "one of: light, moderate, severe",
            })
        }
    };
    let seed = match seed {
        None => 0,
        Some(value) => value.parse().map_err(|_| DisturbanceError::BadValue {
            option: OPTION,
            key: "seed",
            value: value.to_string(),
            expected: "an unsigned 64-bit integer",
        })?,
    };
    let config = TurbulenceConfig {
        model,
        level,
        altitude_m: optional_number(OPTION, "alt", alt)?,
        sigma_m_s: optional_number(OPTION, "sigma", sigma)?,
        sigma_u_m_s: optional_number(OPTION, "sigma_u", sigma_u)?,
        sigma_v_m_s: optional_number(OPTION, "sigma_v", sigma_v)?,
        sigma_w_m_s: optional_number(OPTION, "sigma_w", sigma_w)?,
        scale_length_m: optional_number(OPTION, "L", l)?,
        scale_length_u_m: optional_number(OPTION, "L_u", l_u)?,
        scale_length_v_m: optional_number(OPTION, "L_v", l_v)?,
        scale_length_w_m: optional_number(OPTION, "L_w", l_w)?,
        seed,
        axes: axes.map(str::to_string),
    };
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::discrete::cs25_design_gust_velocity_eas_m_s;
    use crate::disturbance::isa::isa_density_ratio;

    #[test]
    fn gust_specs_parse() {
        let g = parse_gust_spec("1-cos:axis=vertical,H=50,U=10,t0=1").unwrap();
        assert_eq!(g, OneMinusCosine::new(GustAxis::Vertical, 50.0, 10.0, 1.0).unwrap());
        let g: OneMinusCosine = "1-cos:axis=lateral, H=20 ,U=-3".parse().unwrap();
        assert_eq!(g, OneMinusCosine::new(GustAxis::Lateral, 20.0, -3.0, 0.0).unwrap());
        let g = parse_gust_spec("1-cos:H=50,U=cs25,alt=3000,Fg=0.8").unwrap();
        let tas =
            cs25_design_gust_velocity_eas_m_s(3000.0, 50.0, 0.8).unwrap() / isa_density_ratio(3000.0).unwrap().sqrt();
        assert_eq!(g.amplitude_m_s(), tas);
        assert_eq!(g.axis(), GustAxis::Vertical);
        let g = parse_gust_spec("1-cos:H=107,U=cs25,alt=0").unwrap();
        assert!((g.amplitude_m_s() - 17.07).abs() < 1e-12);
    }

    #[test]
    fn bad_gust_specs_say_why() {
        let err = |s: &str| parse_gust_spec(s).unwrap_err().to_string();
        assert_eq!(err("1-cos:H=50,U=10,h=3"), "--gust: unknown key 'h' (expected one of: axis, H, U, t0, alt, Fg)");
        assert_eq!(err("2-cos:H=50,U=10"), "--gust: kind = '2-cos' is not one of: 1-cos");
        assert_eq!(err("1-cos:H=50"), "--gust: missing U");
        assert_eq!(err("1-cos:H=5O,U=1"), "--gust: H = '5O' is not a number");
        assert_eq!(err("1-cos:H=50,U=cs25"), "--gust: U=cs25 needs alt");
        assert_eq!(err("1-cos:H=50,U=3,alt=100"), "--gust: alt and Fg only apply with U=cs25");
        assert_eq!(err("1-cos:H=50,H=5,U=1"), "--gust: key 'H' given twice");
        assert_eq!(err("1-cos:H=50,U=1,axis=up"), "--gust: axis = 'up' is not one of: vertical, lateral");
        assert_eq!(err("1-cos:H=200,U=cs25,alt=0"), "cs25 gust: gradient_m must be within 9 to 107 m, got 200");
        assert_eq!(err("1-cos:H50"), "--gust: 'H50' is not key=value");
    }

    #[test]
    fn turbulence_specs_parse() {
        let s = parse_turbulence_spec("dryden:level=moderate,alt=300,seed=7", 50.0).unwrap();
        let expected =
            TurbulenceSpec::from_altitude(TurbulenceModel::Dryden, TurbulenceLevel::Moderate, 300.0, 50.0, 7).unwrap();
        assert_eq!(s, expected);
        let s = parse_turbulence_spec("vonkarman:sigma=1.5,L=533,sigma_w=1,L_w=300,seed=7,axes=uw", 60.0).unwrap();
        assert_eq!(s.model, TurbulenceModel::VonKarman);
        assert_eq!(s.sigma_m_s, PerAxis { u: 1.5, v: 1.5, w: 1.0 });
        assert_eq!(s.scale_length_m, PerAxis { u: 533.0, v: 533.0, w: 300.0 });
        assert_eq!(s.axes, PerAxis { u: true, v: false, w: true });
        assert_eq!((s.seed, s.airspeed_m_s), (7, 60.0));
        assert_eq!(parse_turbulence_spec("dryden:sigma=1,L=100", 50.0).unwrap().seed, 0);
    }

    #[test]
    fn bad_turbulence_specs_say_why() {
        let err = |s: &str| parse_turbulence_spec(s, 50.0).unwrap_err().to_string();
        assert_eq!(
            err("dryden:sigmaw=1,L=500"),
            "--turbulence: unknown key 'sigmaw' (expected one of: level, alt, sigma, sigma_u, sigma_v, sigma_w, L, L_u, \
             L_v, L_w, seed, axes)"
        );
        assert_eq!(err("karman:sigma=1,L=5"), "--turbulence: model = 'karman' is not one of: dryden, vonkarman");
        assert_eq!(err("dryden:sigma=1"), "--turbulence: missing L_u (or L for all axes)");
        assert_eq!(err("dryden:sigma_u=1,L=3"), "--turbulence: missing sigma_v (or sigma for all axes)");
        assert_eq!(err("dryden:level=light"), "--turbulence: level needs alt");
        assert_eq!(
            err("dryden:level=light,alt=300,sigma=2"),
            "--turbulence: give either level and alt, or sigma and L, not both"
        );
        assert_eq!(err("dryden:seed=1"), "--turbulence: give level and alt, or sigma and L");
        assert_eq!(
            err("dryden:level=calm,alt=3"),
            "--turbulence: level = 'calm' is not one of: light, moderate, severe"
        );
        assert_eq!(err("dryden:sigma=1,L=1,seed=-1"), "--turbulence: seed = '-1' is not an unsigned 64-bit integer");
        assert_eq!(err("dryden:sigma=1,L=1,axes=uu"), "--turbulence: axes = 'uu' is not a set of the letters u, v, w");
        assert_eq!(
            err("dryden:level=light,alt=1"),
            "turbulence: altitude_m must be within 3.048 to 24384 m (10 to 80000 ft), got 1"
        );
    }

    #[test]
    fn toml_configuration_builds_the_disturbances() {
        let text = r#"
            [turbulence]
            model = "dryden"
            level = "moderate"
            altitude_m = 300
            seed = 7

            [[gust]]
            kind = "1-cos"
            axis = "vertical"
            gradient_m = 50
            amplitude_m_s = 10
            start_s = 1

            [[gust]]
            kind = "1-cos"
            axis = "lateral"
            gradient_m = 30
            cs25_altitude_m = 3000
        "#;
        let config: DisturbanceConfig = toml::from_str(text).unwrap();
        let turbulence = config.turbulence.as_ref().unwrap();
        let spec = turbulence.to_spec(50.0).unwrap();
        assert_eq!(spec, parse_turbulence_spec("dryden:level=moderate,alt=300,seed=7", 50.0).unwrap());
        assert_eq!(config.gust[0].to_gust().unwrap(), parse_gust_spec("1-cos:H=50,U=10,t0=1").unwrap());
        assert_eq!(
            config.gust[1].to_gust().unwrap(),
            parse_gust_spec("1-cos:axis=lateral,H=30,U=cs25,alt=3000").unwrap()
        );
        let d = config.build(50.0, 0.01).unwrap();
        assert_eq!(d.pending_gusts(), 2);
        assert!(d.turbulence().is_some());
    }

    #[test]
    fn toml_rejects_unknown_and_inconsistent_fields() {
        let unknown = toml::from_str::<TurbulenceConfig>("model = \"dryden\"\nsigma_x_m_s = 1\n").unwrap_err();
        assert!(unknown.to_string().contains("unknown field `sigma_x_m_s`"), "{unknown}");
        let both: GustConfig =
            toml::from_str("kind = \"1-cos\"\ngradient_m = 20\namplitude_m_s = 3\ncs25_altitude_m = 10\n").unwrap();
        assert_eq!(both.to_gust().unwrap_err().to_string(), "gust: give either amplitude_m_s or cs25_altitude_m");
        let t: TurbulenceConfig = toml::from_str("model = \"vonkarman\"\nsigma_m_s = 1\n").unwrap();
        assert_eq!(
            t.to_spec(50.0).unwrap_err().to_string(),
            "turbulence: missing scale_length_u_m (or scale_length_m for all axes)"
        );
        let no_model = toml::from_str::<TurbulenceConfig>("sigma_m_s = 1\nscale_length_m = 3\n").unwrap_err();
        assert!(no_model.to_string().contains("missing field `model`"), "{no_model}");
    }
}
