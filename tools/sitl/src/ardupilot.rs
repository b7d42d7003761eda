//! ArduPilot's SITL JSON backend (`--model JSON:<ip>`): the binary servo packet ArduPilot sends,
//! the frame-count bookkeeping, and the JSON state the physics backend answers with.
//!
//! # The exchange
//!
//! ArduPilot sends a servo packet by UDP to port 9002 of the physics backend, which answers to
//! the packet's source address with one JSON state. In lockstep ArduPilot waits for that answer
//! before it runs its next loop; it re-sends the same packet (same `frame_count`) when no answer
//! came for a while, so that a restarted physics backend can pick up.
//!
//! Servo packet, little-endian ([`ServoPacket::parse`]):
//!
//! | bytes | field | |
//! |---|---|---|
//! | 0–1 | `uint16 magic` | 18458: 16 channels; 29569: 32 channels (`SERVO_32_ENABLE = 1`) |
//! | 2–3 | `uint16 frame_rate` | Hz, the time step ArduPilot asks for (`SIM_RATE_HZ`); the backend may ignore it |
//! | 4–7 | `uint32 frame_count` | +1 per packet; reset when SITL restarts; repeated on a re-send |
//! | 8… | `uint16 pwm[16 or 32]` | µs, typically 1000–2000 (0 for an unused output) |
//!
//! so a packet is 40 or 72 bytes; any other size, or another magic, is rejected
//! ([`ServoPacketError`]). [`FrameTracker`] classifies each packet's `frame_count`: the next one
//! (step the physics), a repeat (answer again with the same state, do not step), a jump ahead
//! (packets lost: step once, report the count), or a step back (ArduPilot restarted: reset the
//! vehicle to its initial state).
//!
//! The answer ([`JsonState`], [`JsonState::write_frame`]) is one JSON object, preceded and
//! followed by a newline (ArduPilot takes the text between two newlines as one record).
//! Mandatory fields: `timestamp` (s, physics time, increasing; a decrease is taken as a physics
//! reset), `imu.gyro` (rad/s, body FRD), `imu.accel_body` (m/s², body FRD, specific force: at
//! rest it reads (0, 0, −g)), `position` (m, NED from home), `velocity` (m/s, NED), and the
//! attitude as `quaternion` ([w, x, y, z], body → NED) or `attitude` (roll, pitch, yaw in rad);
//! we send the quaternion. Optional fields we can fill: `airspeed` (m/s, used as the pitot's
//! reading), `velocity_wind` (m/s, NED, the air's velocity), `rng_1` (m, a rangefinder),
//! `no_time_sync` and `no_lockstep` (bools). ArduPilot computes latitude and longitude itself
//! from `position` and its home (`--home`), and the magnetometer from its own field model.
//!
//! ArduPilot's parser is a string search, not a JSON parser: it finds a key with `strstr` and
//! reads the value right after the `":`, and vectors with `sscanf("[%f, %f, %f]")`. Hence the
//! compact output (no spaces), `velocity` written before `velocity_wind` (so that the search for
//! `velocity` finds the right key), and no non-finite numbers (JSON has none; serde_json would
//! write `null`): [`JsonState::write_frame`] rejects them, naming the field.
//!
//! # Sources
//!
//! ArduPilot's `libraries/SITL/examples/JSON/readme.md` (packet, fields, framing) and
//! `libraries/SITL/SIM_JSON.h` (the key table of the optional fields).

use serde::Serialize;
use thiserror::Error;

/// Magic of the 16-channel servo packet.
pub const MAGIC_16: u16 = 18458;
/// Magic of the 32-channel servo packet.
pub const MAGIC_32: u16 = 29569;
/// Bytes of the 16-channel packet.
pub const PACKET_LEN_16: usize = 8 + 2 * 16;
/// Bytes of the 32-channel packet.
pub const PACKET_LEN_32: usize = 8 + 2 * 32;
/// The UDP port the physics backend listens on.
pub const DEFAULT_PORT: u16 = 9002;

/// A servo packet that could not be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ServoPacketError {
    /// Shorter than the magic.
    #[error("ArduPilot servo packet: {len} bytes, too short for the magic")]
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// Neither 18458 nor 29569.
    #[error("ArduPilot servo packet: magic {magic} is neither {MAGIC_16} (16 channels) nor {MAGIC_32} (32 channels)")]
    BadMagic {
        /// Magic received.
        magic: u16,
    },
    /// The size does not match the magic.
    #[error("ArduPilot servo packet: magic {magic} needs {expected} bytes, got {len}")]
    WrongSize {
        /// Magic received.
        magic: u16,
        /// Bytes the magic implies.
        expected: usize,
        /// Bytes received.
        len: usize,
    },
}

/// One servo packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoPacket {
    /// Requested physics rate, Hz.
    pub frame_rate_hz: u16,
    /// Frame counter.
    pub frame_count: u32,
    /// Channels in the packet: 16 or 32.
    pub channels: usize,
    /// PWM per channel, µs; entries at and after `channels` are 0.
    pub pwm_us: [u16; 32],
}

impl ServoPacket {
    /// Reads a packet (one UDP datagram).
    pub fn parse(bytes: &[u8]) -> Result<ServoPacket, ServoPacketError> {
        if bytes.len() < 2 {
            return Err(ServoPacketError::TooShort { len: bytes.len() });
        }
        let magic = u16::from_le_bytes([bytes[0], bytes[1]]);
        let (channels, expected) = match magic {
            MAGIC_16 => (16, PACKET_LEN_16),
            MAGIC_32 => (32, PACKET_LEN_32),
            _ => return Err(ServoPacketError::BadMagic { magic }),
        };
        if bytes.len() != expected {
            return Err(ServoPacketError::WrongSize { magic, expected, len: bytes.len() });
        }
        let mut pwm_us = [0u16; 32];
        for (k, p) in pwm_us.iter_mut().take(channels).enumerate() {
            *p = u16::from_le_bytes([bytes[8 + 2 * k], bytes[9 + 2 * k]]);
        }
        Ok(ServoPacket {
            frame_rate_hz: u16::from_le_bytes([bytes[2], bytes[3]]),
            frame_count: u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]),
            channels,
            pwm_us,
        })
    }

    /// The PWM values of the packet's channels.
    pub fn pwm(&self) -> &[u16] {
        &self.pwm_us[..self.channels]
    }

    /// Writes the packet as ArduPilot would (for tests and replay tools) into `out`, which must
    /// hold [`PACKET_LEN_16`] or [`PACKET_LEN_32`] bytes; returns the length.
    pub fn write(&self, out: &mut [u8]) -> Result<usize, ServoPacketError> {
        let (magic, len) = if self.channels == 32 { (MAGIC_32, PACKET_LEN_32) } else { (MAGIC_16, PACKET_LEN_16) };
        if out.len() < len {
            return Err(ServoPacketError::WrongSize { magic, expected: len, len: out.len() });
        }
        out[0..2].copy_from_slice(&magic.to_le_bytes());
        out[2..4].copy_from_slice(&self.frame_rate_hz.to_le_bytes());
        out[4..8].copy_from_slice(&self.frame_count.to_le_bytes());
        for k in 0..(len - 8) / 2 {
            out[8 + 2 * k..10 + 2 * k].copy_from_slice(&self.pwm_us[k].to_le_bytes());
        }
        Ok(len)
    }
}

/// What a packet's frame count means for the physics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameEvent {
    /// The first packet seen: step the physics.
    First,
    /// The next frame: step the physics once.
    Next,
    /// The same frame count as the last packet (ArduPilot re-sent it, or a duplicate datagram):
    /// answer again with the last state, do not step.
    Repeat,
    /// Frames were lost: step once (ArduPilot's time advances by the `timestamp` we send).
    Skipped {
        /// Frame counts missing between the last packet and this one.
        missed: u32,
    },
    /// The frame count went back: ArduPilot restarted. Reset the vehicle, then step.
    Reset {
        /// Last frame count before the reset.
        last: u32,
        /// This packet's frame count.
        now: u32,
    },
}

impl FrameEvent {
    /// Whether the physics should advance one step for this packet.
    pub fn steps(&self) -> bool {
        !matches!(self, FrameEvent::Repeat)
    }
}

/// Classifies frame counts (see [`FrameEvent`]).
#[derive(Debug, Clone, Default)]
pub struct FrameTracker {
    last: Option<u32>,
}

impl FrameTracker {
    /// A tracker that has seen no packet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The frame count of the last packet.
    pub fn last(&self) -> Option<u32> {
        self.last
    }

    /// Classifies `frame_count` and remembers it.
    pub fn observe(&mut self, frame_count: u32) -> FrameEvent {
        let ev = match self.last {
            None => FrameEvent::First,
            Some(last) if frame_count == last => FrameEvent::Repeat,
            Some(last) if frame_count == last.wrapping_add(1) => FrameEvent::Next,
            Some(last) if frame_count > last => FrameEvent::Skipped { missed: frame_count - last - 1 },
            Some(last) => FrameEvent::Reset { last, now: frame_count },
        };
        self.last = Some(frame_count);
        ev
    }
}

/// `imu` of the JSON state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JsonImu {
    /// Body rates (roll, pitch, yaw) about FRD, rad/s.
    pub gyro: [f64; 3],
    /// Specific force along FRD, m/s².
    pub accel_body: [f64; 3],
}

/// The JSON state sent to ArduPilot after each servo packet. The field order is the wire order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JsonState {
    /// Physics time, s.
    pub timestamp: f64,
    /// IMU.
    pub imu: JsonImu,
    /// Position from home, NED, m.
    pub position: [f64; 3],
    /// Attitude quaternion [w, x, y, z], body → NED.
    pub quaternion: [f64; 4],
    /// Velocity over ground, NED, m/s.
    pub velocity: [f64; 3],
    /// Airspeed seen by the pitot, m/s (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub airspeed: Option<f64>,
    /// Wind (air velocity over ground), NED, m/s (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_wind: Option<[f64; 3]>,
    /// Rangefinder 1 distance, m (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rng_1: Option<f64>,
    /// Tell ArduPilot not to pace its clock to the packets' arrival (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub no_time_sync: Option<bool>,
    /// Tell ArduPilot not to run in lockstep (optional).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub no_lockstep: Option<bool>,
}

/// A JSON state that could not be written.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum JsonStateError {
    /// NaN or infinity (JSON has no such numbers; ArduPilot would misread `null`).
    #[error("ArduPilot JSON state: field {field} is not finite")]
    NonFinite {
        /// Field name, as on the wire.
        field: &'static str,
    },
    /// serde_json failed (does not happen when writing into a Vec).
    #[error("ArduPilot JSON state: {0}")]
    Write(String),
}

impl JsonState {
    fn check(&self) -> Result<(), JsonStateError> {
        let fin = |field: &'static str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(JsonStateError::NonFinite { field })
            }
        };
        fin("timestamp", &[self.timestamp])?;
        fin("imu.gyro", &self.imu.gyro)?;
        fin("imu.accel_body", &self.imu.accel_body)?;
        fin("position", &self.position)?;
        fin("quaternion", &self.quaternion)?;
        fin("velocity", &self.velocity)?;
        if let Some(a) = self.airspeed {
            fin("airspeed", &[a])?;
        }
        if let Some(w) = &self.velocity_wind {
            fin("velocity_wind", w)?;
        }
        if let Some(r) = self.rng_1 {
            fin("rng_1", &[r])?;
        }
        Ok(())
    }

    /// Appends `"\n" + compact JSON + "\n"` to `out` (clear it first to reuse its capacity: no
    /// allocation once it has grown to a frame's size). Non-finite values are an error naming
    /// the field, and nothing is appended.
    pub fn write_frame(&self, out: &mut Vec<u8>) -> Result<(), JsonStateError> {
        self.check()?;
        out.push(b'\n');
        serde_json::to_writer(&mut *out, self).map_err(|e| JsonStateError::Write(e.to_string()))?;
        out.push(b'\n');
        Ok(())
    }
}
