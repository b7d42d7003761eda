//! JSON messages: [`Status`] (published), [`Info`] (queryable reply), [`Control`] /
//! [`ControlReply`] (queryable request / reply). One entry point per direction:
//! [`encode_json`] / [`decode_json`].
//!
//! Decoding ignores unknown fields (so a reader can be older than a writer within one protocol
//! version) but requires every field listed here, except those marked with a default.
//! All numbers must be finite: JSON has no NaN / inf (serde_json writes them as `null`, which
//! then fails to decode as a number).

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::{ProtoError, PROTOCOL_VERSION};

/// Largest JSON payload [`decode_json`] accepts.
pub const MAX_JSON_LEN: usize = 1 << 20;

/// How the plant paces its steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Wall-clock paced at `rate_hz`, zero-order hold of the latest command (HIL). JSON
    /// `"free_running"`.
    FreeRunning,
    /// One step per command for the current step (or per `Control::Step`); sim time decoupled
    /// from wall time (deterministic CI / SITL). JSON `"lockstep"`.
    Lockstep,
    /// As fast as possible, latest-wins commands; the watchdog and every other time base is
    /// simulated time (offline runs driven by a script). JSON `"batch"`.
    Batch,
}

impl Mode {
    /// Every mode, in declaration order.
    pub const ALL: [Mode; 3] = [Mode::FreeRunning, Mode::Lockstep, Mode::Batch];

    /// The protocol name (the JSON string): `free_running`, `lockstep`, `batch`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Mode::FreeRunning => "free_running",
            Mode::Lockstep => "lockstep",
            Mode::Batch => "batch",
        }
    }

    /// The mode of a protocol name; `None` for anything else.
    pub fn from_name(s: &str) -> Option<Mode> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Periodic health report, published as JSON on `aeroplant/<plant-id>/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub plant_id: String,
    pub step_index: u64,
    pub sim_time_s: f64,
    pub mode: Mode,
    pub paused: bool,
    pub diverged: bool,
    pub watchdog_active: bool,
    pub counters: Counters,
    pub timing: Timing,
    /// Names of the model's unstable open-loop roots (e.g. `spiral`); see `Info.unstable_modes`.
    /// Absent when the model is stable (and from older plants).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unstable_modes: Vec<String>,
    /// The plant's transport and recorder diagnostics (what the plant counts beyond the protocol's
    /// counters). Absent from older plants; readers that do not need it ignore it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transport: Option<TransportStats>,
    /// The flight condition now, when the plant can move through its envelope. Absent from
    /// older plants and for models without a model family.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flight: Option<FlightStatus>,
}

/// The flight condition of a plant (`Status.flight`, `Info.flight`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightStatus {
    /// True airspeed now, m/s (between model updates the condition runs ahead of the model).
    #[serde(rename = "V_m_s")]
    pub v_m_s: f64,
    /// ISA altitude, when the condition is given by altitude.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub altitude_m: Option<f64>,
    pub rho_kg_m3: f64,
    pub mach: f64,
    pub q_pa: f64,
    /// Trim angle of attack and pitch attitude now.
    pub alpha0_rad: f64,
    pub theta0_rad: f64,
    /// Trim deflections of the model in use (absolute, `Info.surfaces` order), rad.
    pub trim_deflections_rad: Vec<f64>,
    /// The condition of the model in use.
    #[serde(rename = "model_V_m_s")]
    pub model_v_m_s: f64,
    pub model_rho_kg_m3: f64,
    /// The Mach table(s) the model uses, e.g. `aero (Mach 0.15)`.
    pub mach_tables: String,
    /// Models rebuilt since the plant started.
    pub model_updates: u64,
    /// A schedule or move is changing the condition.
    pub moving: bool,
    /// Why the last move was stopped (the model there was refused), when it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held: Option<String>,
    /// Wall time of the last model update (assemble + discretise), s.
    pub last_update_s: f64,
    /// Least-damped elastic root of the model in use.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub least_damped_elastic: Option<LeastDampedRoot>,
}

/// A root λ = re + i·im of the plant's model (1/s, rad/s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeastDampedRoot {
    pub mode: String,
    pub re: f64,
    pub im: f64,
    pub damping_ratio: f64,
    pub frequency_hz: f64,
}

/// Diagnostics of the plant's transports and recorder, cumulative since plant start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TransportStats {
    /// States the runtime published (to every transport).
    pub states_published: u64,
    /// States not handed to zenoh because its I/O ring was full.
    pub states_dropped: u64,
    /// Command payloads longer than the largest valid command (a subset of `rejected_decode`).
    pub oversized: u64,
    /// Decoded commands received over zenoh / iceoryx2.
    pub zenoh_commands: u64,
    pub iox2_commands: u64,
    /// iceoryx2 send or notify failures.
    pub iox2_send_errors: u64,
    /// Recording rows dropped because the recorder's ring was full.
    pub record_rows_dropped: u64,
    /// Times the watchdog fired (transitions into the watchdog state).
    pub watchdog_trips: u64,
    /// Resets since the plant started (as `State.epoch`).
    pub epoch: u32,
    /// As `State.boot_id`.
    pub boot_id: u64,
}

/// Cumulative counters since plant start (not reset by `Control::Reset`). Every command is
/// either accepted or counted in exactly one `rejected_*` counter; the checks run in the order
/// decode, version, length, nonfinite, range, duplicate, stale, future_step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counters {
    /// Commands applied.
    pub commands_accepted: u64,
    /// Lockstep commands for a step before the current one, and iceoryx2 command samples sent
    /// before this plant started (left in the service by an earlier run).
    pub rejected_stale: u64,
    /// Commands whose `seq` was not newer than the last accepted one.
    pub rejected_duplicate: u64,
    /// Commands with a NaN / inf deflection.
    pub rejected_nonfinite: u64,
    /// Commands whose deflection count is not the model's surface count.
    pub rejected_length: u64,
    /// Commands with a deflection outside the surface's `[min_rad, max_rad]` (rejected, never
    /// clipped).
    pub rejected_range: u64,
    /// Payloads that failed to decode (any [`ProtoError`] but a version mismatch).
    pub rejected_decode: u64,
    /// Payloads of another protocol version ([`ProtoError::VersionMismatch`]).
    pub rejected_version: u64,
    /// Lockstep commands for a step beyond the current one.
    pub rejected_future_step: u64,
    /// Control requests carried out.
    pub control_ok: u64,
    /// Control requests refused (bad JSON, not allowed in this mode, unknown name...,
    /// and the rate-limited ones below).
    pub control_refused: u64,
    /// Subset of `control_refused`: requests beyond the plant's control rate limit (a flood).
    pub control_rate_limited: u64,
}

/// Step-timing statistics (free-running; zeros in lockstep). `lateness` = wake-up time minus
/// the step's deadline, `compute` = time to step the model and publish.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Timing {
    pub lateness_p50_ns: u64,
    pub lateness_p99_ns: u64,
    pub lateness_p999_ns: u64,
    pub lateness_max_ns: u64,
    /// Steps whose lateness exceeded one period (a lost cycle).
    pub deadline_misses: u64,
    /// Steps where lateness + compute exceeded one period.
    pub overruns: u64,
    /// Subset of `deadline_misses` that happened while the plant's thread was running (the host
    /// took the CPU): no wait strategy could have avoided them.
    #[serde(default)]
    pub host_stall_misses: u64,
    pub compute_p50_ns: u64,
    pub compute_max_ns: u64,
}

/// Plant description, the JSON reply of the `aeroplant/<plant-id>/info` queryable. Query it
/// again whenever `State.boot_id` changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Info {
    pub plant_id: String,
    /// Must equal [`PROTOCOL_VERSION`]; check with [`Info::check_protocol`].
    pub protocol_version: u16,
    /// Content hash of the loaded model (hex), for provenance.
    pub model_hash: String,
    /// Step in seconds (display; `dt_ns` is exact).
    pub dt_s: f64,
    /// Step in integer ns; `State.sim_time_ns == step_index * dt_ns`.
    pub dt_ns: u64,
    /// Nominal step rate, Hz (= 1 / dt_s).
    pub rate_hz: f64,
    pub mode: Mode,
    /// Control surfaces, in `Command.deflections_rad` order.
    pub surfaces: Vec<SurfaceInfo>,
    /// Outputs, in `State.values` order.
    pub outputs: Vec<OutputInfo>,
    /// Number of model states.
    pub n_states: u64,
    /// How the model's aerodynamics were fitted and how well the fitted model reproduces the
    /// tabulated equation it came from (absent for models without a fit, and from older plants).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitSummary>,
    /// The model's unstable open-loop roots the plant runs with (slow ones: faster divergence and
    /// flutter are refused unless allowed). Absent when the model is stable.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unstable_modes: Vec<UnstableModeInfo>,
    /// The flight condition at start, when the plant can move through its envelope (then
    /// `Status.flight` follows it). Absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flight: Option<FlightStatus>,
}

/// One unstable open-loop root of the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnstableModeInfo {
    /// The root's flight-mode name, as `aeroplant analyze` names roots: `spiral`, `dutch-roll`,
    /// `roll`, `lateral-real-<i>`, `phugoid`, `short-period` (a real one numbered among several:
    /// `short-period-1`, `phugoid-2`…), `elastic:<mode>` (only when allowed), `rigid:<mode>`,
    /// `lag`, `unnamed`.
    pub name: String,
    /// Growth rate Re λ, 1/s.
    pub re_per_s: f64,
    /// Im λ, rad/s (0 for a real root).
    pub im_rad_s: f64,
    /// ln 2 / Re λ, s.
    pub time_to_double_s: f64,
}

/// The model's RFA fit and its gate figures (see the plant's `aeroplant analyze` output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    /// `roger` or `minimum-state`.
    pub method: String,
    pub n_lag_states: u64,
    /// Lag roots γ (nondimensional, p = s b / V).
    pub lag_roots: Vec<f64>,
    /// Largest fitted reduced frequency.
    pub k_fit_max: Option<f64>,
    /// Worst relative root error of the elastic modes, p-k on the fit vs on the table.
    pub gate_root_error: Option<f64>,
    /// Relative difference of the first flutter/divergence speed inside the gate speeds.
    pub gate_crossing_error: Option<f64>,
    /// Worst first-order relative modal response error of the fit.
    pub gate_response_error: Option<f64>,
    /// True when every gate figure is within its threshold.
    pub gate_passed: Option<bool>,
}

/// One control surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceInfo {
    pub name: String,
    /// Always `"rad"` in v1.
    pub unit: String,
    pub min_rad: f64,
    pub max_rad: f64,
    /// Actuator rate limit, rad/s (finite).
    pub rate_limit_rad_s: f64,
}

/// One named output.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutputInfo {
    /// The output's name (see [`crate::outputs`]): `u` … `phi`, `eta_<i>`, `eta_dot_<i>`,
    /// `delta_<surface>`.
    pub name: String,
    /// SI unit string, e.g. `"m/s"`, `"rad"`, `"rad/s"`, `"1"`.
    pub unit: String,
    /// What the name stands for where the position alone does not say it: the case's mode name
    /// of a modal coordinate or rate (e.g. `E01`). Absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

impl Info {
    /// `Err(VersionMismatch)` unless `protocol_version == PROTOCOL_VERSION`.
    pub fn check_protocol(&self) -> Result<(), ProtoError> {
        if self.protocol_version != PROTOCOL_VERSION {
            return Err(ProtoError::VersionMismatch {
                what: "Info",
                expected: PROTOCOL_VERSION,
                actual: self.protocol_version,
            });
        }
        Ok(())
    }

    /// Index of a surface in `Command.deflections_rad`.
    pub fn surface_index(&self, name: &str) -> Option<usize> {
        self.surfaces.iter().position(|s| s.name == name)
    }

    /// Index of an output in `State.values`.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|o| o.name == name)
    }
}

/// Request to the `aeroplant/<plant-id>/control` queryable (JSON query payload), tagged by
/// `"op"`: `{"op":"reset"}`, `{"op":"pause"}`, `{"op":"resume"}`,
/// `{"op":"set_initial_condition","values":[["theta",0.01],["u",1.5]]}`,
/// `{"op":"step","steps":10}`,
/// `{"op":"gust","axis":"vertical","gradient_m":30.0,"amplitude_m_s":3.0,"t0_s":1.0}`. The reply
/// is a [`ControlReply`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Control {
    /// Back to the initial condition: step_index 0, sim time 0, surfaces commanded to trim, flags cleared
    /// (also `DIVERGED`). `seq` and `boot_id` continue.
    Reset,
    /// Stop advancing; states keep being published with the `PAUSED` flag.
    Pause,
    /// Continue after `Pause` (free-running re-anchors its deadlines; no catch-up burst).
    Resume,
    /// Set the initial condition used by the next `Reset`: (output name, value) pairs in SI
    /// units, names from `Info.outputs`; unnamed states are 0. Refused if a name is unknown.
    SetInitialCondition { values: Vec<(String, f64)> },
    /// Advance `steps` steps (1 to [`MAX_CONTROL_STEPS`]) holding the current command, in
    /// lockstep or while paused; refused otherwise. The reply comes when the request is taken
    /// (the steps then run back to back in lockstep, one per tick while paused), and every step
    /// publishes its state. `steps` defaults to 1 when omitted.
    Step {
        #[serde(default = "one")]
        steps: u64,
    },
    /// Start a 1 − cos gust: `axis` `"vertical"` (air moving up) or `"lateral"` (to starboard),
    /// gust gradient `gradient_m` (H, half the gust length), peak `amplitude_m_s` (U, true
    /// airspeed), at plant time `t0_s` (simulated seconds since the last reset; omitted: now).
    /// Refused when the model has no gust input on that axis or `t0_s` is in the past.
    Gust {
        axis: String,
        gradient_m: f64,
        amplitude_m_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        t0_s: Option<f64>,
    },
    /// Move the flight condition to true airspeed `V_m_s` and ISA altitude `altitude_m` or
    /// density `rho_kg_m3` (neither: the case's density), at `rate_V_m_s2`,
    /// `rate_altitude_m_s`, `rate_rho_rel_s` (omitted: the plant's defaults). The plant
    /// rebuilds its model on the way (see `Status.flight`); refused when the model cannot move
    /// (an artifact without a model family), the target is bad or outside the Mach tables, or
    /// (lockstep, batch) the model there is one the plant's stability policy refuses.
    SetFlightCondition {
        #[serde(rename = "V_m_s")]
        v_m_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        altitude_m: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rho_kg_m3: Option<f64>,
        #[serde(default, rename = "rate_V_m_s2", skip_serializing_if = "Option::is_none")]
        rate_v_m_s2: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_altitude_m_s: Option<f64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_rho_rel_s: Option<f64>,
    },
}

fn one() -> u64 {
    1
}

/// Most steps one `Control::Step` may ask for.
pub const MAX_CONTROL_STEPS: u64 = 1_000_000;

/// Reply to a [`Control`] request: `{"ok":true,"reason":""}` or
/// `{"ok":false,"reason":"..."}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ControlReply {
    pub ok: bool,
    /// Empty when `ok`; why not otherwise.
    pub reason: String,
}

impl ControlReply {
    /// `{"ok":true,"reason":""}`.
    pub fn ok() -> Self {
        Self { ok: true, reason: String::new() }
    }

    /// `{"ok":false,"reason":<reason>}`.
    pub fn refused(reason: impl Into<String>) -> Self {
        Self { ok: false, reason: reason.into() }
    }
}

mod sealed {
    pub trait Sealed {}
}

/// The JSON messages of this protocol (sealed: only the types of this crate).
pub trait JsonMessage: Serialize + DeserializeOwned + sealed::Sealed {
    /// Name used in errors.
    const NAME: &'static str;
}

macro_rules! json_message {
    ($($t:ident),*) => {$(
        impl sealed::Sealed for $t {}
        impl JsonMessage for $t {
            const NAME: &'static str = stringify!($t);
        }
    )*};
}
json_message!(Status, Info, Control, ControlReply);

/// Serialize a JSON message to UTF-8 bytes (compact, field order as declared).
pub fn encode_json<T: JsonMessage>(msg: &T) -> Result<Vec<u8>, ProtoError> {
    serde_json::to_vec(msg).map_err(|e| ProtoError::Json { what: T::NAME, reason: e.to_string() })
}

/// Parse a JSON message. Fails (never panics) on invalid UTF-8 / JSON, a schema mismatch or
/// more than [`MAX_JSON_LEN`] bytes.
pub fn decode_json<T: JsonMessage>(bytes: &[u8]) -> Result<T, ProtoError> {
    if bytes.len() > MAX_JSON_LEN {
        return Err(ProtoError::TooLarge { what: T::NAME, max: MAX_JSON_LEN, actual: bytes.len() });
    }
    serde_json::from_slice(bytes).map_err(|e| ProtoError::Json { what: T::NAME, reason: e.to_string() })
}
