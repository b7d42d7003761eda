//! # aeroplant-proto
//!
//! The wire protocol of the aeroplant plant daemon, and the only crate a Rust controller needs:
//!
//! * [`Command`] / [`State`]: the binary messages (zenoh payloads), encoded and decoded with
//!   exactly one function per direction: [`encode_command`] / [`decode_command`] and
//!   [`encode_state`] / [`decode_state`].
//! * [`CommandSample`] / [`StateSample`]: fixed-size `#[repr(C)]` iceoryx2 payloads, with
//!   validated conversions to and from the `Vec`-based messages.
//! * [`Status`], [`Info`], [`Control`], [`ControlReply`]: JSON messages, encoded and decoded with
//!   [`encode_json`] / [`decode_json`].
//! * [`keys`]: every zenoh key expression and iceoryx2 service name, built from a validated
//!   [`PlantId`].
//!
//! `proto/README.md` documents every byte; non-Rust clients work from it alone.
//!
//! No transport (zenoh sessions, iceoryx2 nodes) lives here.

#[cfg(feature = "client")]
pub mod client;
mod codec;
mod error;
mod iox;
mod json;
pub mod keys;
mod messages;
pub mod outputs;

pub use codec::{
    command_len, decode_command, decode_state, encode_command, encode_state, state_len, COMMAND_FIXED_LEN, HEADER_LEN,
    MAX_COMMAND_LEN, MAX_STATE_LEN, STATE_FIXED_LEN,
};
pub use error::ProtoError;
pub use iox::{CommandSample, StateSample, COMMAND_SAMPLE_SIZE, STATE_SAMPLE_SIZE};
pub use json::{
    decode_json, encode_json, Control, ControlReply, Counters, FitSummary, FlightStatus, Info, JsonMessage,
    LeastDampedRoot, Mode, OutputInfo, Status, SurfaceInfo, Timing, TransportStats, UnstableModeInfo,
    MAX_CONTROL_STEPS, MAX_JSON_LEN,
};
pub use keys::PlantId;
pub use messages::{flags, Command, State};

/// Protocol version, carried in every binary message header, every iceoryx2 sample header,
/// `Info.protocol_version`, the iceoryx2 type names (`aeroplant.*Sample.v<N>`) and the zenoh
/// encoding schemas. Decoders reject every other version.
///
/// Bump it on ANY change of a byte layout, of a field's or flag bit's meaning, of a message kind
/// number or of a JSON field's meaning, and add a line here saying why:
///
/// * v1: initial protocol.
/// * v2: one vocabulary from the plant's runtime to the wire. `State` carries the reset `epoch`
///   (the binary State's former reserved u32; a new u32 in `StateSample`, whose `values` move
///   from offset 64 to 72), so a client tells the states after a reset from those before it
///   without comparing values; flag bit 4 (`STALE_COMMAND`, never distinct from `WATCHDOG`) is
///   retired and bit 7 is `BATCH`; `Mode` has `batch` (reported as itself, not as
///   free-running); `Control::Step` is carried out; `cmd_seq_applied` 0 means "none", so a
///   command's `seq` must be ≥ 1; `OutputInfo` has an optional `label` (the case's mode name of
///   a modal coordinate).
pub const PROTOCOL_VERSION: u16 = 2;

/// Magic number opening every binary message: the ASCII bytes `"AEPL"` on the wire
/// (`41 45 50 4C`), i.e. `0x4C50_4541` read as a little-endian u32.
pub const MAGIC: u32 = u32::from_le_bytes(*b"AEPL");

/// Capacity of the commanded / actual surface-deflection vectors (wire cap and sample array).
pub const MAX_SURFACES: usize = 16;

/// Capacity of the state output vector (wire cap and sample array).
pub const MAX_VALUES: usize = 256;

/// Message kind numbers (the u16 after the version in every header).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum MessageKind {
    /// Controller → plant surface command.
    Command = 1,
    /// Plant → controller state.
    State = 2,
}

impl MessageKind {
    /// The kind number on the wire.
    pub const fn as_u16(self) -> u16 {
        self as u16
    }

    /// The kind for a wire number, if it is one of ours.
    pub const fn from_u16(v: u16) -> Option<Self> {
        match v {
            1 => Some(Self::Command),
            2 => Some(Self::State),
            _ => None,
        }
    }

    /// Name for error messages; "unknown" for numbers that are not a kind.
    pub const fn name_of(v: u16) -> &'static str {
        match Self::from_u16(v) {
            Some(Self::Command) => "Command",
            Some(Self::State) => "State",
            None => "unknown",
        }
    }
}
