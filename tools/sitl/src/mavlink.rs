//! MAVLink 2 framing and the six messages of PX4's simulator interface.
//!
//! # What this module owns
//!
//! * Framing ([`Sender::encode`], [`encode_frame`]): the MAVLink 2 frame
//!   `STX=0xFD, len, incompat_flags, compat_flags, seq, sysid, compid, msgid (3 bytes, LE),
//!   payload, checksum (2 bytes, LE)`, the checksum being CRC-16/MCRF4XX (the "X.25" CRC of
//!   the MAVLink documentation: init 0xFFFF, reflected polynomial 0x8408, no final xor) over
//!   every byte after the STX and then the message's `CRC_EXTRA`. Trailing zero bytes of the
//!   payload are dropped (MAVLink 2 payload truncation; at least one byte is kept, as the
//!   reference implementations do). Sequence numbers wrap at 256 per [`Sender`].
//! * Decoding ([`Decoder`]): a streaming decoder for a TCP byte stream, fed any number of bytes
//!   at a time. It resynchronises on garbage (bytes before a start marker are dropped and
//!   counted), checks the CRC of every known message (a mismatch drops one byte and rescans, so
//!   a false start marker never swallows a real frame), skips MAVLink 1 frames of known ids
//!   whole (checksum verified; other MAVLink 1 frames are scanned through as noise), skips
//!   MAVLink 2 frames of unknown ids whole when a plausible header follows them (their
//!   checksum cannot be checked without the id's CRC_EXTRA), and accepts signed frames (the
//!   13-byte signature is skipped, not verified). It never panics and never allocates; its
//!   buffer holds two maximum-size frames.
//!
//!   On a TCP stream from an autopilot there is no noise; the resynchronisation matters when
//!   the bridge joins a stream mid-frame. A false start marker makes the decoder wait for the
//!   length that marker claims (at most one maximum-size frame) before it can reject it, so
//!   after a reconnect call [`Decoder::clear`] rather than feed a stale tail.
//! * The messages ([`Message`]): HEARTBEAT (0), COMMAND_LONG (76), HIL_ACTUATOR_CONTROLS (93),
//!   HIL_SENSOR (107), HIL_GPS (113), HIL_STATE_QUATERNION (115), with all their fields and
//!   extensions. Field order on the wire is MAVLink's: base fields sorted by type size (largest
//!   first, stable), then the extension fields in declaration order. A received payload shorter
//!   than the message (truncated, or from an older dialect without the extensions) is read as
//!   zero-extended; a longer one (a newer dialect's extensions) is read up to our length.
//!
//! # Units
//!
//! The message structs keep MAVLink's field names and units (documented per field: m/s², rad/s,
//! gauss, hPa, degE7, mm, cm/s, cdeg, µs). The [`crate::sensors`] module fills them from SI.
//!
//! # Sources
//!
//! The message definitions are MAVLink's `common.xml` (field types, extensions, `CRC_EXTRA`
//! values: HEARTBEAT 50, COMMAND_LONG 152, HIL_ACTUATOR_CONTROLS 47, HIL_SENSOR 108, HIL_GPS
//! 124, HIL_STATE_QUATERNION 4); the serialization rules are MAVLink's "Packet Serialization"
//! page. The golden vectors of `tests/golden/mavlink_v2.json` are made by pymavlink 2.4.50
//! (`tests/golden/gen_golden.py`) and the tests compare our frames with them byte for byte.
//!
//! # Why a hand-written codec
//!
//! The `mavlink` crate (0.17.1) with only its `common` dialect took 24.6 s (debug) and 34.6 s
//! (release) to build from scratch with `-j2` on the 2-core development machine, about 25 s of
//! it in the mavlink crates themselves (a 1.5 MB generated `common.rs`, built from the XML by a
//! build script, plus quick-xml, crc-any and num-derive, which the workspace does not otherwise
//! build). This whole crate, whose dependencies are all shared with the main crate, builds in
//! 1.5 s (debug) and 2.1 s (release) on the same machine. This module covers the six messages
//! the bridges need in about a thousand lines, encodes into a caller-provided buffer and
//! decodes without allocation, and its errors name the message and the byte count.

use thiserror::Error;

/// MAVLink 2 start-of-frame marker.
pub const STX_V2: u8 = 0xFD;
/// MAVLink 1 start-of-frame marker (such frames are skipped).
pub const STX_V1: u8 = 0xFE;
/// Bytes of a MAVLink 2 header, STX included.
pub const HEADER_LEN_V2: usize = 10;
/// Bytes of the checksum.
pub const CHECKSUM_LEN: usize = 2;
/// Bytes of a MAVLink 2 signature (incompat flag 0x01).
pub const SIGNATURE_LEN: usize = 13;
/// Largest MAVLink 2 frame: header, 255 payload bytes, checksum, signature.
pub const MAX_FRAME_LEN: usize = HEADER_LEN_V2 + 255 + CHECKSUM_LEN + SIGNATURE_LEN;
/// The incompat flag of a signed frame.
pub const INCOMPAT_FLAG_SIGNED: u8 = 0x01;

/// HEARTBEAT message id.
pub const MSG_ID_HEARTBEAT: u32 = 0;
/// COMMAND_LONG message id.
pub const MSG_ID_COMMAND_LONG: u32 = 76;
/// HIL_ACTUATOR_CONTROLS message id.
pub const MSG_ID_HIL_ACTUATOR_CONTROLS: u32 = 93;
/// HIL_SENSOR message id.
pub const MSG_ID_HIL_SENSOR: u32 = 107;
/// HIL_GPS message id.
pub const MSG_ID_HIL_GPS: u32 = 113;
/// HIL_STATE_QUATERNION message id.
pub const MSG_ID_HIL_STATE_QUATERNION: u32 = 115;

/// MAV_CMD_SET_MESSAGE_INTERVAL (param1 = message id, param2 = interval in µs): what PX4 sends
/// right after connecting, to ask for HIL_STATE_QUATERNION ground truth.
pub const MAV_CMD_SET_MESSAGE_INTERVAL: u16 = 511;
/// MAV_MODE_FLAG_SAFETY_ARMED, in HEARTBEAT.base_mode and HIL_ACTUATOR_CONTROLS.mode.
pub const MAV_MODE_FLAG_SAFETY_ARMED: u8 = 128;
/// HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP, in HIL_ACTUATOR_CONTROLS.flags.
pub const HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP: u64 = 1;

/// HIL_SENSOR.fields_updated groups as PX4 tests them (`(fields & GROUP) == GROUP`: every bit of
/// a group must be set for PX4 to take that sensor).
pub mod fields_updated {
    /// xacc, yacc, zacc.
    pub const ACCEL: u32 = 0b111;
    /// xgyro, ygyro, zgyro.
    pub const GYRO: u32 = 0b111 << 3;
    /// xmag, ymag, zmag.
    pub const MAG: u32 = 0b111 << 6;
    /// abs_pressure (bit 9), pressure_alt (bit 11), temperature (bit 12).
    pub const BARO: u32 = (1 << 9) | (1 << 11) | (1 << 12);
    /// diff_pressure (bit 10).
    pub const DIFF_PRESS: u32 = 1 << 10;
    /// HIL_SENSOR_UPDATED_RESET: a full reset of the simulated sensors.
    pub const RESET: u32 = 1 << 31;
    /// Every sensor.
    pub const ALL: u32 = ACCEL | GYRO | MAG | BARO | DIFF_PRESS;
}

/// A frame that could not be encoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum EncodeError {
    /// The caller's buffer is too small for the frame.
    #[error("MAVLink {message}: frame needs {needed} bytes, the buffer has {available}")]
    BufferTooSmall {
        /// Message name.
        message: &'static str,
        /// Bytes the frame needs.
        needed: usize,
        /// Bytes the buffer has.
        available: usize,
    },
}

/// What the decoder dropped instead of returning a message (see [`Decoder::next_event`]).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum Skipped {
    /// A known message whose checksum did not match: its start marker is dropped and the
    /// stream rescanned from the next byte.
    #[error("MAVLink message id {msg_id} ({message}): bad checksum (got {got:#06x}, computed {computed:#06x}); resynchronising")]
    BadCrc {
        /// Message id of the header.
        msg_id: u32,
        /// Message name.
        message: &'static str,
        /// Checksum on the wire.
        got: u16,
        /// Checksum computed over the frame.
        computed: u16,
    },
    /// A well-formed frame of a message id this module does not define (its checksum cannot be
    /// checked without the id's CRC_EXTRA), skipped whole.
    #[error("MAVLink message id {msg_id}: not a message of this codec; {len} bytes skipped")]
    UnknownMessage {
        /// Message id of the header.
        msg_id: u32,
        /// Frame bytes skipped.
        len: usize,
    },
    /// A MAVLink 1 frame of a known id with a valid checksum, skipped whole (the bridges speak
    /// MAVLink 2 only).
    #[error("MAVLink 1 frame (message id {msg_id}): skipped, {len} bytes")]
    V1Frame {
        /// Message id of the header.
        msg_id: u32,
        /// Frame bytes skipped.
        len: usize,
    },
}

/// The header fields of a decoded or encoded frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Header {
    /// Sequence number.
    pub seq: u8,
    /// System id of the sender.
    pub sys_id: u8,
    /// Component id of the sender.
    pub comp_id: u8,
    /// Message id.
    pub msg_id: u32,
    /// Incompat flags (0x01: signed).
    pub incompat_flags: u8,
    /// Compat flags.
    pub compat_flags: u8,
}

/// A decoded frame: its header and its message.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Header.
    pub header: Header,
    /// Message.
    pub message: Message,
}

// ------------------------------------------------------------------------------------------
// CRC

/// CRC-16/MCRF4XX accumulation of one byte (MAVLink's `crc_accumulate`).
#[inline]
pub fn crc_accumulate(byte: u8, crc: u16) -> u16 {
    let mut tmp = byte ^ (crc & 0xFF) as u8;
    tmp ^= tmp << 4;
    let t = tmp as u16;
    (crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4)
}

/// CRC-16/MCRF4XX of `bytes`, starting from 0xFFFF.
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0xFFFF, |crc, &b| crc_accumulate(b, crc))
}

/// `CRC_EXTRA` and full payload length (extensions included) of a known message id.
pub fn message_info(msg_id: u32) -> Option<(&'static str, u8, usize)> {
    Some(match msg_id {
        MSG_ID_HEARTBEAT => ("HEARTBEAT", Heartbeat::CRC_EXTRA, Heartbeat::LEN),
        MSG_ID_COMMAND_LONG => ("COMMAND_LONG", CommandLong::CRC_EXTRA, CommandLong::LEN),
        MSG_ID_HIL_ACTUATOR_CONTROLS => {
            ("HIL_ACTUATOR_CONTROLS", HilActuatorControls::CRC_EXTRA, HilActuatorControls::LEN)
        }
        MSG_ID_HIL_SENSOR => ("HIL_SENSOR", HilSensor::CRC_EXTRA, HilSensor::LEN),
        MSG_ID_HIL_GPS => ("HIL_GPS", HilGps::CRC_EXTRA, HilGps::LEN),
        MSG_ID_HIL_STATE_QUATERNION => ("HIL_STATE_QUATERNION", HilStateQuaternion::CRC_EXTRA, HilStateQuaternion::LEN),
        _ => return None,
    })
}

// ------------------------------------------------------------------------------------------
// Little-endian field writer / reader over a fixed payload buffer.

struct Put<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl Put<'_> {
    fn bytes<const N: usize>(&mut self, b: [u8; N]) {
        self.buf[self.at..self.at + N].copy_from_slice(&b);
        self.at += N;
    }
    fn u8(&mut self, v: u8) {
        self.bytes(v.to_le_bytes())
    }
    fn u16(&mut self, v: u16) {
        self.bytes(v.to_le_bytes())
    }
    fn i16(&mut self, v: i16) {
        self.bytes(v.to_le_bytes())
    }
    fn u32(&mut self, v: u32) {
        self.bytes(v.to_le_bytes())
    }
    fn i32(&mut self, v: i32) {
        self.bytes(v.to_le_bytes())
    }
    fn u64(&mut self, v: u64) {
        self.bytes(v.to_le_bytes())
    }
    fn f32(&mut self, v: f32) {
        self.bytes(v.to_le_bytes())
    }
}

/// Reads a payload zero-extended to the message length (MAVLink 2 truncation).
struct Get<'a> {
    buf: &'a [u8],
    at: usize,
}

impl Get<'_> {
    fn bytes<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.buf.get(self.at + k).copied().unwrap_or(0);
        }
        self.at += N;
        out
    }
    fn u8(&mut self) -> u8 {
        u8::from_le_bytes(self.bytes())
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.bytes())
    }
    fn i16(&mut self) -> i16 {
        i16::from_le_bytes(self.bytes())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.bytes())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.bytes())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.bytes())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.bytes())
    }
}

// ------------------------------------------------------------------------------------------
// Messages

/// HEARTBEAT (0). PX4's simulator module sends one when it connects (autopilot = 12, PX4) and
/// the simulator is expected to answer with sensor data; the bridge may send its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Heartbeat {
    /// A bitfield for use for autopilot-specific flags.
    pub custom_mode: u32,
    /// MAV_TYPE of the system (the field `type` of common.xml).
    pub mav_type: u8,
    /// MAV_AUTOPILOT (12: PX4, 3: ArduPilot, 8: invalid, for a non-autopilot component).
    pub autopilot: u8,
    /// MAV_MODE_FLAG bitmap (128: armed).
    pub base_mode: u8,
    /// MAV_STATE.
    pub system_status: u8,
    /// MAVLink version (3 for MAVLink 2 senders).
    pub mavlink_version: u8,
}

impl Heartbeat {
    /// CRC_EXTRA of common.xml.
    pub const CRC_EXTRA: u8 = 50;
    /// Payload bytes.
    pub const LEN: usize = 9;
    fn put(&self, p: &mut Put) {
        p.u32(self.custom_mode);
        p.u8(self.mav_type);
        p.u8(self.autopilot);
        p.u8(self.base_mode);
        p.u8(self.system_status);
        p.u8(self.mavlink_version);
    }
    fn get(g: &mut Get) -> Self {
        Self {
            custom_mode: g.u32(),
            mav_type: g.u8(),
            autopilot: g.u8(),
            base_mode: g.u8(),
            system_status: g.u8(),
            mavlink_version: g.u8(),
        }
    }
}

/// COMMAND_LONG (76). PX4's simulator module sends MAV_CMD_SET_MESSAGE_INTERVAL (511) with
/// param1 = 115 (HIL_STATE_QUATERNION) and param2 = 5000 µs after connecting; the simulator
/// may honour it (ground truth at 200 Hz) or ignore it. No COMMAND_ACK is expected.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandLong {
    /// Parameter 1.
    pub param1: f32,
    /// Parameter 2.
    pub param2: f32,
    /// Parameter 3.
    pub param3: f32,
    /// Parameter 4.
    pub param4: f32,
    /// Parameter 5.
    pub param5: f32,
    /// Parameter 6.
    pub param6: f32,
    /// Parameter 7.
    pub param7: f32,
    /// MAV_CMD.
    pub command: u16,
    /// Target system.
    pub target_system: u8,
    /// Target component.
    pub target_component: u8,
    /// 0: first transmission; 1..255: confirmations.
    pub confirmation: u8,
}

impl CommandLong {
    /// CRC_EXTRA of common.xml.
    pub const CRC_EXTRA: u8 = 152;
    /// Payload bytes.
    pub const LEN: usize = 33;
    fn put(&self, p: &mut Put) {
        for v in [self.param1, self.param2, self.param3, self.param4, self.param5, self.param6, self.param7] {
            p.f32(v);
        }
        p.u16(self.command);
        p.u8(self.target_system);
        p.u8(self.target_component);
        p.u8(self.confirmation);
    }
    fn get(g: &mut Get) -> Self {
        Self {
            param1: g.f32(),
            param2: g.f32(),
            param3: g.f32(),
            param4: g.f32(),
            param5: g.f32(),
            param6: g.f32(),
            param7: g.f32(),
            command: g.u16(),
            target_system: g.u8(),
            target_component: g.u8(),
            confirmation: g.u8(),
        }
    }
}

/// HIL_ACTUATOR_CONTROLS (93), autopilot → simulator: PX4's actuator outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HilActuatorControls {
    /// Timestamp, µs (PX4: its lockstep clock, i.e. the time_usec of the last HIL_SENSOR).
    pub time_usec: u64,
    /// HIL_ACTUATOR_CONTROLS_FLAGS bitmap (bit 0: lockstep).
    pub flags: u64,
    /// Control outputs −1…1 (PX4: servos −1…1, motors 0…1; all zero while disarmed).
    pub controls: [f32; 16],
    /// MAV_MODE_FLAG bitmap (PX4: 1 = custom mode enabled, | 128 when armed).
    pub mode: u8,
}

impl HilActuatorControls {
    /// CRC_EXTRA of common.xml.
    pub const CRC_EXTRA: u8 = 47;
    /// Payload bytes.
    pub const LEN: usize = 81;
    fn put(&self, p: &mut Put) {
        p.u64(self.time_usec);
        p.u64(self.flags);
        for &c in &self.controls {
            p.f32(c);
        }
        p.u8(self.mode);
    }
    fn get(g: &mut Get) -> Self {
        let time_usec = g.u64();
        let flags = g.u64();
        let mut controls = [0.0; 16];
        for c in &mut controls {
            *c = g.f32();
        }
        Self { time_usec, flags, controls, mode: g.u8() }
    }
}

/// HIL_SENSOR (107), simulator → autopilot: the IMU, magnetometer, barometer and differential
/// pressure, body axes FRD ("NED body frame" in common.xml).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HilSensor {
    /// Timestamp, µs. PX4 sets its lockstep clock from the HIL_SENSOR with id 0.
    pub time_usec: u64,
    /// Specific force along x (forward), m/s².
    pub xacc: f32,
    /// Specific force along y (starboard), m/s².
    pub yacc: f32,
    /// Specific force along z (down), m/s².
    pub zacc: f32,
    /// Angular rate about x, rad/s.
    pub xgyro: f32,
    /// Angular rate about y, rad/s.
    pub ygyro: f32,
    /// Angular rate about z, rad/s.
    pub zgyro: f32,
    /// Magnetic field along x, gauss.
    pub xmag: f32,
    /// Magnetic field along y, gauss.
    pub ymag: f32,
    /// Magnetic field along z, gauss.
    pub zmag: f32,
    /// Absolute pressure, hPa.
    pub abs_pressure: f32,
    /// Differential (pitot) pressure, hPa.
    pub diff_pressure: f32,
    /// Altitude from pressure, m.
    pub pressure_alt: f32,
    /// Temperature, °C.
    pub temperature: f32,
    /// HIL_SENSOR_UPDATED_FLAGS bitmap (see [`fields_updated`]).
    pub fields_updated: u32,
    /// Sensor instance (extension): PX4 takes 0 as the primary IMU and lockstep clock.
    pub id: u8,
}

impl HilSensor {
    /// CRC_EXTRA of common.xml.
    pub const CRC_EXTRA: u8 = 108;
    /// Payload bytes (64 base + 1 extension).
    pub const LEN: usize = 65;
    fn put(&self, p: &mut Put) {
        p.u64(self.time_usec);
        for v in [
            self.xacc,
            self.yacc,
            self.zacc,
            self.xgyro,
            self.ygyro,
            self.zgyro,
            self.xmag,
            self.ymag,
            self.zmag,
            self.abs_pressure,
            self.diff_pressure,
            self.pressure_alt,
            self.temperature,
        ] {
            p.f32(v);
        }
        p.u32(self.fields_updated);
        p.u8(self.id);
    }
    fn get(g: &mut Get) -> Self {
        Self {
            time_usec: g.u64(),
            xacc: g.f32(),
            yacc: g.f32(),
            zacc: g.f32(),
            xgyro: g.f32(),
            ygyro: g.f32(),
            zgyro: g.f32(),
            xmag: g.f32(),
            ymag: g.f32(),
            zmag: g.f32(),
            abs_pressure: g.f32(),
            diff_pressure: g.f32(),
            pressure_alt: g.f32(),
            temperature: g.f32(),
            fields_updated: g.u32(),
            id: g.u8(),
        }
    }
}

/// HIL_GPS (113), simulator → autopilot: a GNSS fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HilGps {
    /// Timestamp, µs (PX4 copies it to the fix's UTC time).
    pub time_usec: u64,
    /// Latitude (WGS-84), degE7.
    pub lat: i32,
    /// Longitude (WGS-84), degE7.
    pub lon: i32,
    /// Altitude, mm, positive up (PX4 uses it as both MSL and ellipsoid altitude).
    pub alt: i32,
    /// Horizontal accuracy: PX4 reads it as eph in cm (common.xml: HDOP × 100); 65535 unknown.
    pub eph: u16,
    /// Vertical accuracy: PX4 reads it as epv in cm (common.xml: VDOP × 100); 65535 unknown.
    pub epv: u16,
    /// Ground speed, cm/s; 65535 unknown.
    pub vel: u16,
    /// Velocity north, cm/s.
    pub vn: i16,
    /// Velocity east, cm/s.
    pub ve: i16,
    /// Velocity down, cm/s.
    pub vd: i16,
    /// Course over ground, cdeg 0…35999; 65535 unknown.
    pub cog: u16,
    /// 0–1: no fix, 2: 2D, 3: 3D.
    pub fix_type: u8,
    /// Satellites visible (PX4: satellites used); 255 unknown.
    pub satellites_visible: u8,
    /// GPS instance (extension).
    pub id: u8,
    /// Vehicle yaw relative to north, cdeg (extension); 0 not available, 36000 north.
    pub yaw: u16,
}

impl HilGps {
    /// CRC_EXTRA of common.xml.
    pub const CRC_EXTRA: u8 = 124;
    /// Payload bytes (36 base + 3 extension).
    pub const LEN: usize = 39;
    fn put(&self, p: &mut Put) {
        p.u64(self.time_usec);
        p.i32(self.lat);
        p.i32(self.lon);
        p.i32(self.alt);
        p.u16(self.eph);
        p.u16(self.epv);
        p.u16(self.vel);
        p.i16(self.vn);
        p.i16(self.ve);
        p.i16(self.vd);
        p.u16(self.cog);
        p.u8(self.fix_type);
        p.u8(self.satellites_visible);
        p.u8(self.id);
        p.u16(self.yaw);
    }
    fn get(g: &mut Get) -> Self {
        Self {
            time_usec: g.u64(),
            lat: g.i32(),
            lon: g.i32(),
            alt: g.i32(),
            eph: g.u16(),
            epv: g.u16(),
            vel: g.u16(),
            vn: g.i16(),
            ve: g.i16(),
            vd: g.i16(),
            cog: g.u16(),
            fix_type: g.u8(),
            satellites_visible: g.u8(),
            id: g.u8(),
            yaw: g.u16(),
        }
    }
}

/// HIL_STATE_QUATERNION (115), simulator → autopilot: the ground-truth state (PX4 publishes it
/// as ground-truth topics only; its estimator does not use it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HilStateQuaternion {
    /// Timestamp, µs.
    pub time_usec: u64,
    /// Attitude quaternion [w, x, y, z], body (FRD) → NED.
    pub attitude_quaternion: [f32; 4],
    /// Body roll rate, rad/s.
    pub rollspeed: f32,
    /// Body pitch rate, rad/s.
    pub pitchspeed: f32,
    /// Body yaw rate, rad/s.
    pub yawspeed: f32,
    /// Latitude, degE7.
    pub lat: i32,
    /// Longitude, degE7.
    pub lon: i32,
    /// Altitude, mm.
    pub alt: i32,
    /// Ground speed north, cm/s.
    pub vx: i16,
    /// Ground speed east, cm/s.
    pub vy: i16,
    /// Ground speed down, cm/s.
    pub vz: i16,
    /// Indicated airspeed, cm/s.
    pub ind_airspeed: u16,
    /// True airspeed, cm/s.
    pub true_airspeed: u16,
    /// Acceleration x (body), mG.
    pub xacc: i16,
    /// Acceleration y (body), mG.
    pub yacc: i16,
    /// Acceleration z (body), mG.
    pub zacc: i16,
}

impl HilStateQuaternion {
    /// CRC_EXTRA of common.xml.
    pub const CRC_EXTRA: u8 = 4;
    /// Payload bytes.
    pub const LEN: usize = 64;
    fn put(&self, p: &mut Put) {
        p.u64(self.time_usec);
        for &q in &self.attitude_quaternion {
            p.f32(q);
        }
        p.f32(self.rollspeed);
        p.f32(self.pitchspeed);
        p.f32(self.yawspeed);
        p.i32(self.lat);
        p.i32(self.lon);
        p.i32(self.alt);
        p.i16(self.vx);
        p.i16(self.vy);
        p.i16(self.vz);
        p.u16(self.ind_airspeed);
        p.u16(self.true_airspeed);
        p.i16(self.xacc);
        p.i16(self.yacc);
        p.i16(self.zacc);
    }
    fn get(g: &mut Get) -> Self {
        let time_usec = g.u64();
        let mut attitude_quaternion = [0.0; 4];
        for q in &mut attitude_quaternion {
            *q = g.f32();
        }
        Self {
            time_usec,
            attitude_quaternion,
            rollspeed: g.f32(),
            pitchspeed: g.f32(),
            yawspeed: g.f32(),
            lat: g.i32(),
            lon: g.i32(),
            alt: g.i32(),
            vx: g.i16(),
            vy: g.i16(),
            vz: g.i16(),
            ind_airspeed: g.u16(),
            true_airspeed: g.u16(),
            xacc: g.i16(),
            yacc: g.i16(),
            zacc: g.i16(),
        }
    }
}

/// One of the messages of this codec.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// HEARTBEAT (0).
    Heartbeat(Heartbeat),
    /// COMMAND_LONG (76).
    CommandLong(CommandLong),
    /// HIL_ACTUATOR_CONTROLS (93).
    HilActuatorControls(HilActuatorControls),
    /// HIL_SENSOR (107).
    HilSensor(HilSensor),
    /// HIL_GPS (113).
    HilGps(HilGps),
    /// HIL_STATE_QUATERNION (115).
    HilStateQuaternion(HilStateQuaternion),
}

impl Message {
    /// Message id.
    pub fn id(&self) -> u32 {
        match self {
            Message::Heartbeat(_) => MSG_ID_HEARTBEAT,
            Message::CommandLong(_) => MSG_ID_COMMAND_LONG,
            Message::HilActuatorControls(_) => MSG_ID_HIL_ACTUATOR_CONTROLS,
            Message::HilSensor(_) => MSG_ID_HIL_SENSOR,
            Message::HilGps(_) => MSG_ID_HIL_GPS,
            Message::HilStateQuaternion(_) => MSG_ID_HIL_STATE_QUATERNION,
        }
    }

    /// Message name as in common.xml.
    pub fn name(&self) -> &'static str {
        message_info(self.id()).map_or("?", |(name, _, _)| name)
    }

    /// Writes the full (untruncated) payload into `out` and returns its length.
    pub fn write_payload(&self, out: &mut [u8; 255]) -> usize {
        let mut p = Put { buf: out, at: 0 };
        match self {
            Message::Heartbeat(m) => m.put(&mut p),
            Message::CommandLong(m) => m.put(&mut p),
            Message::HilActuatorControls(m) => m.put(&mut p),
            Message::HilSensor(m) => m.put(&mut p),
            Message::HilGps(m) => m.put(&mut p),
            Message::HilStateQuaternion(m) => m.put(&mut p),
        }
        p.at
    }

    /// Reads a message of id `msg_id` from a (possibly truncated or longer) payload; `None` for
    /// an id this codec does not define.
    pub fn parse(msg_id: u32, payload: &[u8]) -> Option<Message> {
        let mut g = Get { buf: payload, at: 0 };
        Some(match msg_id {
            MSG_ID_HEARTBEAT => Message::Heartbeat(Heartbeat::get(&mut g)),
            MSG_ID_COMMAND_LONG => Message::CommandLong(CommandLong::get(&mut g)),
            MSG_ID_HIL_ACTUATOR_CONTROLS => Message::HilActuatorControls(HilActuatorControls::get(&mut g)),
            MSG_ID_HIL_SENSOR => Message::HilSensor(HilSensor::get(&mut g)),
            MSG_ID_HIL_GPS => Message::HilGps(HilGps::get(&mut g)),
            MSG_ID_HIL_STATE_QUATERNION => Message::HilStateQuaternion(HilStateQuaternion::get(&mut g)),
            _ => return None,
        })
    }
}

// ------------------------------------------------------------------------------------------
// Encoding

/// Encodes `message` as an unsigned MAVLink 2 frame into `out` and returns the frame length.
/// The payload's trailing zero bytes are truncated (at least one byte is kept).
pub fn encode_frame(seq: u8, sys_id: u8, comp_id: u8, message: &Message, out: &mut [u8]) -> Result<usize, EncodeError> {
    let mut payload = [0u8; 255];
    let full = message.write_payload(&mut payload);
    let mut len = full;
    while len > 1 && payload[len - 1] == 0 {
        len -= 1;
    }
    let needed = HEADER_LEN_V2 + len + CHECKSUM_LEN;
    if out.len() < needed {
        return Err(EncodeError::BufferTooSmall { message: message.name(), needed, available: out.len() });
    }
    let id = message.id().to_le_bytes();
    out[..HEADER_LEN_V2].copy_from_slice(&[STX_V2, len as u8, 0, 0, seq, sys_id, comp_id, id[0], id[1], id[2]]);
    out[HEADER_LEN_V2..HEADER_LEN_V2 + len].copy_from_slice(&payload[..len]);
    let crc_extra = message_info(message.id()).map_or(0, |(_, extra, _)| extra);
    let crc = crc_accumulate(crc_extra, crc16(&out[1..HEADER_LEN_V2 + len]));
    out[HEADER_LEN_V2 + len..needed].copy_from_slice(&crc.to_le_bytes());
    Ok(needed)
}

/// A sender's identity and its sequence counter.
#[derive(Debug, Clone)]
pub struct Sender {
    /// System id written into every frame.
    pub sys_id: u8,
    /// Component id written into every frame.
    pub comp_id: u8,
    seq: u8,
}

impl Sender {
    /// A sender starting at sequence number 0.
    pub fn new(sys_id: u8, comp_id: u8) -> Self {
        Self { sys_id, comp_id, seq: 0 }
    }

    /// The sequence number the next frame will carry.
    pub fn next_seq(&self) -> u8 {
        self.seq
    }

    /// Sets the sequence number of the next frame.
    pub fn set_next_seq(&mut self, seq: u8) {
        self.seq = seq;
    }

    /// Encodes `message` into `out` (at least [`MAX_FRAME_LEN`] bytes always suffice) and
    /// advances the sequence number (wrapping at 256) only on success.
    pub fn encode(&mut self, message: &Message, out: &mut [u8]) -> Result<usize, EncodeError> {
        let n = encode_frame(self.seq, self.sys_id, self.comp_id, message, out)?;
        self.seq = self.seq.wrapping_add(1);
        Ok(n)
    }
}

// ------------------------------------------------------------------------------------------
// Decoding

const DECODER_BUF: usize = 2 * MAX_FRAME_LEN;

/// Counters of a [`Decoder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Messages returned.
    pub messages: u64,
    /// Bytes dropped while looking for a start marker (garbage, false markers).
    pub garbage_bytes: u64,
    /// Known messages with a bad checksum.
    pub bad_crc: u64,
    /// Frames of unknown message ids skipped.
    pub unknown: u64,
    /// MAVLink 1 frames skipped.
    pub v1_frames: u64,
}

/// Streaming MAVLink 2 decoder for a byte stream (see the module documentation).
///
/// ```
/// use aeroplant_sitl::mavlink::{Decoder, Heartbeat, Message, Sender, MAX_FRAME_LEN};
/// let mut buf = [0u8; MAX_FRAME_LEN];
/// let n = Sender::new(1, 1).encode(&Message::Heartbeat(Heartbeat::default()), &mut buf).unwrap();
/// let mut dec = Decoder::new();
/// let mut got = Vec::new();
/// dec.feed(&buf[..n], |ev| got.push(ev));
/// assert!(matches!(got[0], Ok(ref f) if f.header.msg_id == 0));
/// ```
pub struct Decoder {
    buf: [u8; DECODER_BUF],
    len: usize,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self { buf: [0; DECODER_BUF], len: 0, stats: DecoderStats::default() }
    }

    /// Counters since construction.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Drops every buffered byte (after a reconnect).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Copies as many bytes of `data` as the buffer has room for and returns how many; call
    /// [`Decoder::next_event`] until it returns `None` to make room again.
    pub fn push(&mut self, data: &[u8]) -> usize {
        let n = data.len().min(DECODER_BUF - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&data[..n]);
        self.len += n;
        n
    }

    /// Pushes all of `data`, calling `on_event` for every message or skipped frame.
    pub fn feed(&mut self, mut data: &[u8], mut on_event: impl FnMut(Result<Frame, Skipped>)) {
        loop {
            let n = self.push(data);
            data = &data[n..];
            while let Some(ev) = self.next_event() {
                on_event(ev);
            }
            if data.is_empty() {
                return;
            }
        }
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    /// The next message or skipped frame from the buffered bytes, or `None` when more bytes
    /// are needed. When it returns `None` the buffer holds less than two frames' worth, so a
    /// following [`Decoder::push`] has room.
    pub fn next_event(&mut self) -> Option<Result<Frame, Skipped>> {
        loop {
            // Drop everything before the first start marker.
            let start = self.buf[..self.len].iter().position(|&b| b == STX_V2 || b == STX_V1);
            match start {
                None => {
                    self.stats.garbage_bytes += self.len as u64;
                    self.len = 0;
                    return None;
                }
                Some(s) if s > 0 => {
                    self.stats.garbage_bytes += s as u64;
                    self.drop_front(s);
                }
                Some(_) => {}
            }
            match self.try_frame() {
                Attempt::NeedMore => return None,
                Attempt::Garbage => {
                    self.stats.garbage_bytes += 1;
                    self.drop_front(1);
                }
                Attempt::Done(consumed, ev) => {
                    self.drop_front(consumed);
                    match &ev {
                        Ok(_) => self.stats.messages += 1,
                        Err(Skipped::BadCrc { .. }) => self.stats.bad_crc += 1,
                        Err(Skipped::UnknownMessage { .. }) => self.stats.unknown += 1,
                        Err(Skipped::V1Frame { .. }) => self.stats.v1_frames += 1,
                    }
                    return Some(ev);
                }
            }
        }
    }

    /// Looks at the frame starting at buf[0] (a start marker).
    fn try_frame(&mut self) -> Attempt {
        let b = &self.buf[..self.len];
        if b[0] == STX_V1 {
            // v1: STX, len, seq, sysid, compid, msgid, payload, crc
            if b.len() < 6 {
                return Attempt::NeedMore;
            }
            let plen = b[1] as usize;
            let total = 6 + plen + CHECKSUM_LEN;
            let msg_id = b[5] as u32;
            return self.verify_or_lookahead(total, 6 + plen, msg_id, true);
        }
        if b.len() < HEADER_LEN_V2 {
            return Attempt::NeedMore;
        }
        let plen = b[1] as usize;
        let incompat = b[2];
        if incompat & !INCOMPAT_FLAG_SIGNED != 0 {
            // Unknown incompat flags: not a frame we could understand; treat the marker as noise.
            return Attempt::Garbage;
        }
        let sig = if incompat & INCOMPAT_FLAG_SIGNED != 0 { SIGNATURE_LEN } else { 0 };
        let total = HEADER_LEN_V2 + plen + CHECKSUM_LEN + sig;
        let msg_id = u32::from_le_bytes([b[7], b[8], b[9], 0]);
        self.verify_or_lookahead(total, HEADER_LEN_V2 + plen, msg_id, false)
    }

    /// `total`: frame length; `crc_at`: offset of the checksum.
    fn verify_or_lookahead(&self, total: usize, crc_at: usize, msg_id: u32, v1: bool) -> Attempt {
        let b = &self.buf[..self.len];
        match message_info(msg_id) {
            Some((name, crc_extra, _)) => {
                if b.len() < total {
                    return Attempt::NeedMore;
                }
                let computed = crc_accumulate(crc_extra, crc16(&b[1..crc_at]));
                let got = u16::from_le_bytes([b[crc_at], b[crc_at + 1]]);
                if computed != got {
                    // Report once per false/corrupt marker, then rescan from the next byte.
                    return Attempt::Done(1, Err(Skipped::BadCrc { msg_id, message: name, got, computed }));
                }
                if v1 {
                    return Attempt::Done(total, Err(Skipped::V1Frame { msg_id, len: total }));
                }
                let header =
                    Header { seq: b[4], sys_id: b[5], comp_id: b[6], msg_id, incompat_flags: b[2], compat_flags: b[3] };
                let payload = &b[HEADER_LEN_V2..crc_at];
                match Message::parse(msg_id, payload) {
                    Some(message) => Attempt::Done(total, Ok(Frame { header, message })),
                    None => Attempt::Garbage,
                }
            }
            None if v1 => Attempt::Garbage,
            None => {
                // The checksum cannot be checked: accept the frame only if a plausible header
                // follows it (a start marker and, for MAVLink 2, valid incompat flags: three bytes
                // of look-ahead), otherwise treat the marker as noise.
                let need = total + 3;
                if b.len() < need {
                    if need > DECODER_BUF {
                        return Attempt::Garbage;
                    }
                    return Attempt::NeedMore;
                }
                let next_ok = match b[total] {
                    STX_V2 => b[total + 2] & !INCOMPAT_FLAG_SIGNED == 0,
                    STX_V1 => true,
                    _ => false,
                };
                if next_ok {
                    Attempt::Done(total, Err(Skipped::UnknownMessage { msg_id, len: total }))
                } else {
                    Attempt::Garbage
                }
            }
        }
    }
}

enum Attempt {
    NeedMore,
    Garbage,
    Done(usize, Result<Frame, Skipped>),
}
