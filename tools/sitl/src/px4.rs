//! What PX4's `simulator_mavlink` module sends, classified: the pure-logic half of a PX4 bridge
//! (no socket, no clock).
//!
//! PX4 connects to the simulator's TCP server ([`DEFAULT_TCP_PORT`]), sends a HEARTBEAT
//! (autopilot 12), a COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL asking for HIL_STATE_QUATERNION
//! every 5000 µs, and then one HIL_ACTUATOR_CONTROLS per lockstep cycle (`flags` bit 0: PX4
//! runs lockstep; `mode` bit 128: armed). [`Px4Link::handle`] turns each decoded frame into a
//! [`Px4Event`] and keeps what the bridge needs to know: armed, lockstep, the requested
//! ground-truth interval, and whether PX4's actuator time went backwards (PX4 restarted).
//!
//! [`SensorClock`] is the simulator's side of the lockstep clock: the `time_usec` of each
//! HIL_SENSOR, advancing by a whole number of microseconds per step (PX4 takes the clock of the
//! HIL_SENSOR with id 0 as its own).
//!
//! Source: PX4-Autopilot's `src/modules/simulation/simulator_mavlink` (its message handling and
//! what it sends), MAVLink `common.xml`.

use crate::mavlink::{
    Frame, Message, HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP, MAV_CMD_SET_MESSAGE_INTERVAL, MAV_MODE_FLAG_SAFETY_ARMED,
    MSG_ID_HIL_STATE_QUATERNION,
};

/// PX4's default simulator TCP port (instance n uses 4560 + n).
pub const DEFAULT_TCP_PORT: u16 = 4560;
/// MAV_AUTOPILOT_PX4, in PX4's HEARTBEAT.
pub const MAV_AUTOPILOT_PX4: u8 = 12;

/// One frame from PX4, classified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Px4Event {
    /// A HEARTBEAT; PX4 sends one when it connects.
    Heartbeat {
        /// base_mode bit 128.
        armed: bool,
    },
    /// MAV_CMD_SET_MESSAGE_INTERVAL for HIL_STATE_QUATERNION (ground truth). An interval of
    /// 0 or below means "default rate" or "stop" in MAVLink; PX4 asks for 5000 µs.
    GroundTruthRequested {
        /// Interval, µs.
        interval_us: f32,
    },
    /// HIL_ACTUATOR_CONTROLS: the outputs of one PX4 cycle.
    Actuators {
        /// PX4's clock, µs.
        time_usec: u64,
        /// Outputs −1…1 (servos) or 0…1 (motors); all 0 while disarmed.
        controls: [f32; 16],
        /// mode bit 128.
        armed: bool,
        /// flags bit 0.
        lockstep: bool,
        /// The time went back from the previous HIL_ACTUATOR_CONTROLS: PX4 restarted.
        restarted: bool,
    },
    /// Anything else (other commands, the simulator's own messages echoed): nothing to do.
    Ignored {
        /// Message id.
        msg_id: u32,
    },
}

/// The bridge's view of PX4's state.
#[derive(Debug, Clone, Default)]
pub struct Px4Link {
    /// Armed, from the last HIL_ACTUATOR_CONTROLS or HEARTBEAT.
    pub armed: bool,
    /// Lockstep flag of the last HIL_ACTUATOR_CONTROLS (None before the first).
    pub lockstep: Option<bool>,
    /// The ground-truth interval PX4 asked for, µs.
    pub ground_truth_interval_us: Option<f32>,
    /// PX4's clock in the last HIL_ACTUATOR_CONTROLS, µs.
    pub last_actuator_time_usec: Option<u64>,
    /// HEARTBEATs received.
    pub heartbeats: u64,
}

impl Px4Link {
    /// A link that has received nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Classifies one decoded frame and updates the state.
    pub fn handle(&mut self, frame: &Frame) -> Px4Event {
        match frame.message {
            Message::Heartbeat(h) => {
                self.heartbeats += 1;
                self.armed = h.base_mode & MAV_MODE_FLAG_SAFETY_ARMED != 0;
                Px4Event::Heartbeat { armed: self.armed }
            }
            Message::CommandLong(c)
                if c.command == MAV_CMD_SET_MESSAGE_INTERVAL && c.param1 == MSG_ID_HIL_STATE_QUATERNION as f32 =>
            {
                self.ground_truth_interval_us = Some(c.param2);
                Px4Event::GroundTruthRequested { interval_us: c.param2 }
            }
            Message::HilActuatorControls(a) => {
                let restarted = self.last_actuator_time_usec.is_some_and(|t| a.time_usec < t);
                self.last_actuator_time_usec = Some(a.time_usec);
                self.armed = a.mode & MAV_MODE_FLAG_SAFETY_ARMED != 0;
                let lockstep = a.flags & HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP != 0;
                self.lockstep = Some(lockstep);
                Px4Event::Actuators {
                    time_usec: a.time_usec,
                    controls: a.controls,
                    armed: self.armed,
                    lockstep,
                    restarted,
                }
            }
            ref m => Px4Event::Ignored { msg_id: m.id() },
        }
    }
}

/// The HIL_SENSOR clock: `time_usec` advancing by a whole number of µs per step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorClock {
    /// Step, µs.
    pub dt_usec: u64,
    /// Time of the next HIL_SENSOR, µs.
    pub next_usec: u64,
}

impl SensorClock {
    /// A clock of step `dt_s` (rounded to whole µs, at least 1 µs) whose first sample is at
    /// `start_usec`.
    pub fn new(dt_s: f64, start_usec: u64) -> Self {
        let dt = (dt_s * 1e6).round();
        let dt_usec = if dt.is_finite() && dt >= 1.0 { dt as u64 } else { 1 };
        Self { dt_usec, next_usec: start_usec }
    }

    /// The step actually used, s (what the plant should integrate over, so that the plant's
    /// time and PX4's agree exactly).
    pub fn dt_s(&self) -> f64 {
        self.dt_usec as f64 * 1e-6
    }

    /// The time stamp of this step's HIL_SENSOR; advances the clock.
    pub fn tick(&mut self) -> u64 {
        let t = self.next_usec;
        self.next_usec += self.dt_usec;
        t
    }
}
