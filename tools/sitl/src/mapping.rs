//! Autopilot outputs → surface deflections: a table (serde, TOML friendly) from output channels
//! to the plant's named surfaces, with gains, optional mixing and limits.
//!
//! # Conventions
//!
//! * Channels are 0-based output indices: PX4's `HIL_ACTUATOR_CONTROLS.controls[k]` (16
//!   channels), ArduPilot's servo packet `pwm[k]` (16 or 32 channels; SERVO1 is index 0).
//! * Every channel is first normalised to u ∈ [−1, 1]:
//!   * `input = "px4"`: u is PX4's control value as is (servos −1…1), clamped;
//!   * `input = "pwm"`: u = (pwm − trim)/(max − trim) above trim and (pwm − trim)/(trim − min)
//!     below, clamped, with each channel's `min_us`, `trim_us`, `max_us` (default 1000, 1500,
//!     2000 µs, overridden per channel in `[[pwm]]`). A PWM of 0 (ArduPilot: output not
//!     configured) reads as u = 0.
//! * Each surface's deflection is δ = clamp(Σ gain_rad · u_channel, min_rad, max_rad) in rad,
//!   positive as the plant's surface is (the male-uav case: trailing edge down). One term is a
//!   plain channel → surface map; two terms mix, e.g. V-tail ruddervators from separate
//!   elevator and rudder channels: left = g_e u_e + g_r u_r, right = g_e u_e − g_r u_r. Both
//!   autopilots normally mix themselves (PX4's control allocation, ArduPilot's
//!   SERVOn_FUNCTION 79/80 for a V-tail) and then each channel maps to one surface; the sign of
//!   the gain absorbs the servo's direction.
//! * The deflection is a perturbation about the plant's trim: the limits must bracket 0.
//! * The throttle (`[throttle] channel = k`, optional) is absolute, a fraction of full thrust in
//!   [0, 1]: PX4's motor output as is (0…1, clamped); a PWM channel from its `min_us` (0) to
//!   `max_us` (1), clamped (its `trim_us` plays no part). A PWM of 0 (output not configured)
//!   gives no throttle: the caller holds the trim throttle.
//!
//! # Example: the male-uav case (surfaces `aileron_L`, `aileron_R`, `ruddervator_L`, `ruddervator_R`)
//!
//! ArduPilot with SERVO1 = aileron, SERVO2 = elevator, SERVO4 = rudder (not mixed by ArduPilot),
//! ±20° ailerons, ±15° elevator and ±10° rudder authority on the ruddervators, limited to ±25°:
//!
//! ```toml
//! input = "pwm"
//!
//! [[pwm]]
//! channel = 1
//! min_us = 1100
//! trim_us = 1520
//! max_us = 1900
//!
//! [[surface]]
//! name = "aileron_L"
//! min_rad = -0.35
//! max_rad = 0.35
//! mix = [{ channel = 0, gain_rad = -0.349 }]
//!
//! [[surface]]
//! name = "aileron_R"
//! min_rad = -0.35
//! max_rad = 0.35
//! mix = [{ channel = 0, gain_rad = 0.349 }]
//!
//! [[surface]]
//! name = "ruddervator_L"
//! min_rad = -0.436
//! max_rad = 0.436
//! mix = [{ channel = 1, gain_rad = 0.262 }, { channel = 3, gain_rad = 0.175 }]
//!
//! [[surface]]
//! name = "ruddervator_R"
//! min_rad = -0.436
//! max_rad = 0.436
//! mix = [{ channel = 1, gain_rad = 0.262 }, { channel = 3, gain_rad = -0.175 }]
//! ```
//!
//! (Right aileron trailing edge down for a positive roll command, rolls left: the signs
//! depend on the autopilot's servo configuration, and the tests of this table only check the
//! arithmetic.)
//!
//! Every validation error is one line naming the surface, channel and field ([`MappingError`]).

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Channels of PX4's HIL_ACTUATOR_CONTROLS.
pub const PX4_CHANNELS: usize = 16;
/// Channels of ArduPilot's largest servo packet.
pub const PWM_CHANNELS: usize = 32;

/// How channel values are normalised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputConvention {
    /// PX4's actuator controls, −1…1.
    Px4,
    /// PWM in µs with a trim (ArduPilot).
    Pwm,
}

/// One channel's PWM calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PwmChannel {
    /// Channel index (0-based).
    pub channel: usize,
    /// PWM at u = −1, µs.
    #[serde(default = "default_min_us")]
    pub min_us: f64,
    /// PWM at u = 0, µs.
    #[serde(default = "default_trim_us")]
    pub trim_us: f64,
    /// PWM at u = +1, µs.
    #[serde(default = "default_max_us")]
    pub max_us: f64,
}

fn default_min_us() -> f64 {
    1000.0
}
fn default_trim_us() -> f64 {
    1500.0
}
fn default_max_us() -> f64 {
    2000.0
}

/// One term of a surface's mix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MixTerm {
    /// Channel index (0-based).
    pub channel: usize,
    /// Deflection per unit normalised input, rad.
    pub gain_rad: f64,
}

/// One surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceMap {
    /// The plant's surface name.
    pub name: String,
    /// Lower deflection limit, rad.
    pub min_rad: f64,
    /// Upper deflection limit, rad.
    pub max_rad: f64,
    /// The channels and gains summed into this surface.
    pub mix: Vec<MixTerm>,
}

/// The mapping table as written (deserialize it with the caller's TOML or JSON parser, then
/// validate it with [`Mapping::new`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingTable {
    /// How channel values are normalised.
    pub input: InputConvention,
    /// Per-channel PWM calibration (only with `input = "pwm"`).
    #[serde(default)]
    pub pwm: Vec<PwmChannel>,
    /// The surfaces, in the order of the output array.
    #[serde(rename = "surface")]
    pub surfaces: Vec<SurfaceMap>,
    /// The engine's throttle channel, when the autopilot flies one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throttle: Option<ThrottleMap>,
}

/// `[throttle]`: the channel of the autopilot's throttle (absolute, 0…1; see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrottleMap {
    /// Channel index (0-based).
    pub channel: usize,
}

/// A table that is not valid.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MappingError {
    /// No surfaces.
    #[error("mapping: no [[surface]] entries")]
    NoSurfaces,
    /// A surface listed twice.
    #[error("mapping: surface {name} listed twice")]
    DuplicateSurface {
        /// Surface name.
        name: String,
    },
    /// A surface the plant does not have.
    #[error("mapping: surface {name} is not a surface of the plant ({known})")]
    UnknownSurface {
        /// Surface name.
        name: String,
        /// The plant's surfaces, comma separated.
        known: String,
    },
    /// A surface with no mix terms.
    #[error("mapping: surface {surface}: mix is empty")]
    EmptyMix {
        /// Surface name.
        surface: String,
    },
    /// A channel beyond the convention's channel count.
    #[error("mapping: surface {surface}: channel {channel} out of range (the {input} input has channels 0..{count})")]
    ChannelOutOfRange {
        /// Surface name.
        surface: String,
        /// Channel index.
        channel: usize,
        /// Input convention.
        input: &'static str,
        /// Channel count.
        count: usize,
    },
    /// The same channel twice in one surface's mix.
    #[error("mapping: surface {surface}: channel {channel} appears twice in mix")]
    DuplicateTerm {
        /// Surface name.
        surface: String,
        /// Channel index.
        channel: usize,
    },
    /// A NaN or infinite number.
    #[error("mapping: surface {surface}: {field} = {value} is not finite")]
    NonFinite {
        /// Surface name.
        surface: String,
        /// Field name.
        field: &'static str,
        /// Value.
        value: f64,
    },
    /// Limits that do not bracket zero or are reversed.
    #[error("mapping: surface {surface}: limits min_rad = {min_rad}, max_rad = {max_rad} must satisfy min_rad < 0 < max_rad")]
    BadLimits {
        /// Surface name.
        surface: String,
        /// Lower limit.
        min_rad: f64,
        /// Upper limit.
        max_rad: f64,
    },
    /// A PWM calibration that is not min < trim < max.
    #[error("mapping: pwm channel {channel}: min_us = {min_us}, trim_us = {trim_us}, max_us = {max_us} must satisfy min_us < trim_us < max_us")]
    BadPwm {
        /// Channel index.
        channel: usize,
        /// min_us.
        min_us: f64,
        /// trim_us.
        trim_us: f64,
        /// max_us.
        max_us: f64,
    },
    /// A PWM channel calibrated twice, or out of range.
    #[error("mapping: pwm channel {channel}: {problem}")]
    PwmChannel {
        /// Channel index.
        channel: usize,
        /// What is wrong.
        problem: &'static str,
    },
    /// A `[[pwm]]` table with `input = "px4"`.
    #[error("mapping: [[pwm]] calibration given but input = \"px4\"")]
    PwmWithPx4,
    /// The throttle channel out of range or mixed into a surface.
    #[error("mapping: [throttle] channel {channel}: {problem}")]
    Throttle {
        /// Channel index.
        channel: usize,
        /// What is wrong.
        problem: String,
    },
}

/// A failure to map one set of channel values.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MapError {
    /// `map_px4` on a PWM table or the other way round.
    #[error("mapping: the table's input is {table}, the values are {given}")]
    WrongInput {
        /// The table's convention.
        table: &'static str,
        /// The values' convention.
        given: &'static str,
    },
    /// The output slice does not have one entry per surface.
    #[error("mapping: output has {len} entries for {surfaces} surfaces")]
    OutputLen {
        /// Output length.
        len: usize,
        /// Surfaces.
        surfaces: usize,
    },
    /// A channel value is NaN or infinite.
    #[error("mapping: channel {channel} value {value} is not finite")]
    NonFinite {
        /// Channel index.
        channel: usize,
        /// Value.
        value: f64,
    },
    /// The packet has fewer channels than the table uses.
    #[error("mapping: channel {channel} is used but the packet has {len} channels")]
    MissingChannel {
        /// Channel index.
        channel: usize,
        /// Channels in the packet.
        len: usize,
    },
}

fn name_of(c: InputConvention) -> &'static str {
    match c {
        InputConvention::Px4 => "px4",
        InputConvention::Pwm => "pwm",
    }
}

#[derive(Debug, Clone, Copy)]
struct PwmCal {
    min_us: f64,
    trim_us: f64,
    max_us: f64,
}

/// A validated mapping table.
#[derive(Debug, Clone)]
pub struct Mapping {
    table: MappingTable,
    pwm: [PwmCal; PWM_CHANNELS],
}

impl Mapping {
    /// Validates `table`; with `plant_surfaces`, every surface name must be one of them.
    pub fn new(table: MappingTable, plant_surfaces: Option<&[&str]>) -> Result<Mapping, MappingError> {
        let (input, count) = match table.input {
            InputConvention::Px4 => ("px4", PX4_CHANNELS),
            InputConvention::Pwm => ("pwm", PWM_CHANNELS),
        };
        if table.surfaces.is_empty() {
            return Err(MappingError::NoSurfaces);
        }
        for (k, s) in table.surfaces.iter().enumerate() {
            if table.surfaces[..k].iter().any(|t| t.name == s.name) {
                return Err(MappingError::DuplicateSurface { name: s.name.clone() });
            }
            if let Some(known) = plant_surfaces {
                if !known.contains(&s.name.as_str()) {
                    return Err(MappingError::UnknownSurface { name: s.name.clone(), known: known.join(", ") });
                }
            }
            let nonfinite = |field, value: f64| MappingError::NonFinite { surface: s.name.clone(), field, value };
            if !s.min_rad.is_finite() {
                return Err(nonfinite("min_rad", s.min_rad));
            }
            if !s.max_rad.is_finite() {
                return Err(nonfinite("max_rad", s.max_rad));
            }
            if !(s.min_rad < 0.0 && 0.0 < s.max_rad) {
                return Err(MappingError::BadLimits {
                    surface: s.name.clone(),
                    min_rad: s.min_rad,
                    max_rad: s.max_rad,
                });
            }
            if s.mix.is_empty() {
                return Err(MappingError::EmptyMix { surface: s.name.clone() });
            }
            for (j, t) in s.mix.iter().enumerate() {
                if t.channel >= count {
                    return Err(MappingError::ChannelOutOfRange {
                        surface: s.name.clone(),
                        channel: t.channel,
                        input,
                        count,
                    });
                }
                if s.mix[..j].iter().any(|u| u.channel == t.channel) {
                    return Err(MappingError::DuplicateTerm { surface: s.name.clone(), channel: t.channel });
                }
                if !t.gain_rad.is_finite() {
                    return Err(nonfinite("gain_rad", t.gain_rad));
                }
            }
        }
        let mut pwm = [PwmCal { min_us: 1000.0, trim_us: 1500.0, max_us: 2000.0 }; PWM_CHANNELS];
        if table.input == InputConvention::Px4 && !table.pwm.is_empty() {
            return Err(MappingError::PwmWithPx4);
        }
        for (k, p) in table.pwm.iter().enumerate() {
            if p.channel >= PWM_CHANNELS {
                return Err(MappingError::PwmChannel { channel: p.channel, problem: "out of range (channels 0..32)" });
            }
            if table.pwm[..k].iter().any(|q| q.channel == p.channel) {
                return Err(MappingError::PwmChannel { channel: p.channel, problem: "calibrated twice" });
            }
            let ok = [p.min_us, p.trim_us, p.max_us].iter().all(|x| x.is_finite())
                && p.min_us < p.trim_us
                && p.trim_us < p.max_us;
            if !ok {
                return Err(MappingError::BadPwm {
                    channel: p.channel,
                    min_us: p.min_us,
                    trim_us: p.trim_us,
                    max_us: p.max_us,
                });
            }
            pwm[p.channel] = PwmCal { min_us: p.min_us, trim_us: p.trim_us, max_us: p.max_us };
        }
        if let Some(t) = table.throttle {
            if t.channel >= count {
                return Err(MappingError::Throttle {
                    channel: t.channel,
                    problem: format!("out of range (the {input} input has channels 0..{count})"),
                });
            }
            if let Some(s) = table.surfaces.iter().find(|s| s.mix.iter().any(|m| m.channel == t.channel)) {
                return Err(MappingError::Throttle {
                    channel: t.channel,
                    problem: format!("also mixed into surface {}", s.name),
                });
            }
        }
        Ok(Mapping { table, pwm })
    }

    /// The throttle (0…1) from PX4's actuator controls; `None` without a `[throttle]` channel.
    pub fn throttle_px4(&self, controls: &[f32; PX4_CHANNELS]) -> Result<Option<f64>, MapError> {
        self.check_input(InputConvention::Px4)?;
        let Some(t) = self.table.throttle else { return Ok(None) };
        let v = controls[t.channel];
        if !v.is_finite() {
            return Err(MapError::NonFinite { channel: t.channel, value: v as f64 });
        }
        Ok(Some((v as f64).clamp(0.0, 1.0)))
    }

    /// The throttle (0…1) from ArduPilot's PWM values; `None` without a `[throttle]` channel
    /// or when its PWM is 0 (not configured).
    pub fn throttle_pwm(&self, pwm_us: &[u16]) -> Result<Option<f64>, MapError> {
        self.check_input(InputConvention::Pwm)?;
        let Some(t) = self.table.throttle else { return Ok(None) };
        let p = *pwm_us.get(t.channel).ok_or(MapError::MissingChannel { channel: t.channel, len: pwm_us.len() })?;
        if p == 0 {
            return Ok(None);
        }
        let cal = self.pwm[t.channel];
        Ok(Some(((p as f64 - cal.min_us) / (cal.max_us - cal.min_us)).clamp(0.0, 1.0)))
    }

    fn check_input(&self, given: InputConvention) -> Result<(), MapError> {
        if self.table.input != given {
            return Err(MapError::WrongInput { table: name_of(self.table.input), given: name_of(given) });
        }
        Ok(())
    }

    /// The table.
    pub fn table(&self) -> &MappingTable {
        &self.table
    }

    /// Surface names in output order.
    pub fn surface_names(&self) -> impl Iterator<Item = &str> {
        self.table.surfaces.iter().map(|s| s.name.as_str())
    }

    fn mix(&self, u: impl Fn(usize) -> f64, out_rad: &mut [f64]) {
        for (o, s) in out_rad.iter_mut().zip(&self.table.surfaces) {
            let d: f64 = s.mix.iter().map(|t| t.gain_rad * u(t.channel)).sum();
            *o = d.clamp(s.min_rad, s.max_rad);
        }
    }

    fn check(&self, given: InputConvention, out_len: usize) -> Result<(), MapError> {
        self.check_input(given)?;
        if out_len != self.table.surfaces.len() {
            return Err(MapError::OutputLen { len: out_len, surfaces: self.table.surfaces.len() });
        }
        Ok(())
    }

    /// Deflections (rad, in surface order) from PX4's actuator controls.
    pub fn map_px4(&self, controls: &[f32; PX4_CHANNELS], out_rad: &mut [f64]) -> Result<(), MapError> {
        self.check(InputConvention::Px4, out_rad.len())?;
        for s in &self.table.surfaces {
            for t in &s.mix {
                let v = controls[t.channel];
                if !v.is_finite() {
                    return Err(MapError::NonFinite { channel: t.channel, value: v as f64 });
                }
            }
        }
        self.mix(|c| (controls[c] as f64).clamp(-1.0, 1.0), out_rad);
        Ok(())
    }

    /// Deflections (rad, in surface order) from ArduPilot's PWM values (µs).
    pub fn map_pwm(&self, pwm_us: &[u16], out_rad: &mut [f64]) -> Result<(), MapError> {
        self.check(InputConvention::Pwm, out_rad.len())?;
        for s in &self.table.surfaces {
            for t in &s.mix {
                if t.channel >= pwm_us.len() {
                    return Err(MapError::MissingChannel { channel: t.channel, len: pwm_us.len() });
                }
            }
        }
        self.mix(|c| self.normalise_pwm(c, pwm_us[c]), out_rad);
        Ok(())
    }

    /// u ∈ [−1, 1] of PWM value `pwm_us` on `channel` (0 for a PWM of 0 or a channel out of range).
    pub fn normalise_pwm(&self, channel: usize, pwm_us: u16) -> f64 {
        let Some(cal) = self.pwm.get(channel) else { return 0.0 };
        if pwm_us == 0 {
            return 0.0;
        }
        let p = pwm_us as f64;
        let u = if p >= cal.trim_us {
            (p - cal.trim_us) / (cal.max_us - cal.trim_us)
        } else {
            (p - cal.trim_us) / (cal.trim_us - cal.min_us)
        };
        u.clamp(-1.0, 1.0)
    }
}
