//! The plant's transports: the adapters that connect the runtime's traits ([`CommandSource`],
//! [`StateSink`], [`ControlSource`](crate::runtime::ControlSource)) to zenoh ([`zenoh`]) and
//! iceoryx2 ([`iox2`]), speaking the wire protocol of `aeroplant-proto` (`proto/README.md`).
//!
//! The runtime already speaks the protocol's vocabulary (step numbering from the last reset and
//! its epoch, flag bits, mode names, `cmd_seq_applied` with 0 for none, output names, counter
//! names), so what this module owns is small:
//!
//! * [`Wire`]: shared (`Arc`) by every adapter, immutable data and atomics only:
//!   * the [`Info`] built from the plant (and its encoded reply);
//!   * encoding a runtime state into a [`State`] / [`StateSample`] (a field-by-field copy);
//!   * admission at arrival ([`Wire::admit`], the runtime's own [`admit`] rule applied against
//!     the newest published state), so a bad command never displaces a good one in the
//!     latest-wins slot and the counters are current without waiting for a step;
//!   * [`TransportCounters`] (decode and version failures, and the commands refused at
//!     arrival, under the protocol's counter names) added to the runtime's counters of the same
//!     names in the published [`Status`] ([`Wire::status_json`]).
//! * [`control`]: the Control request path (Reset applies the initial condition stored by
//!   `set_initial_condition`), bounded by a timeout so a stopped runtime still answers.
//! * [`Fanout`]: several adapters behind one set of runtime traits.
//!
//! **A paced real-time thread never blocks on zenoh**: free-running and batch, it pushes states
//! into a wait-free SPSC ring (rtrb) drained by a zenoh I/O thread, and it takes commands from a
//! slot with `try_lock`. In lockstep, which has no wall-clock deadline, it puts the state itself
//! (one thread wake-up less per step; see [`zenoh`]).
//! iceoryx2 publishing and polling are non-blocking and happen on the real-time thread itself.

pub mod control;
pub mod iox2;
pub mod zenoh;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use aeroplant_proto::keys::PlantKeys;
use aeroplant_proto::{
    encode_json, Counters, Info, State, StateSample, Status, Timing, TransportStats,
    MAX_SURFACES as PROTO_MAX_SURFACES, MAX_VALUES, PROTOCOL_VERSION,
};

use crate::plant::{ActuatorLimits, DiscretePlant};
use crate::runtime::{admit, CommandSource, IncomingCommand, Mode, OutgoingState, Rejection, RuntimeStatus, StateSink};

/// A transport could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("iceoryx2: {0}")]
    Iox2(String),
    #[error("{0}")]
    Setup(String),
}

/// Transport-level counters (cumulative since start): what never reaches the runtime.
#[derive(Debug, Default)]
pub struct TransportCounters {
    /// `rejected_decode`: payloads that did not decode (garbage, truncated, oversized, bad
    /// padding...).
    pub rejected_decode: AtomicU64,
    /// `rejected_version`: payloads of another protocol version.
    pub rejected_version: AtomicU64,
    /// Subset of `rejected_decode`: payloads longer than the largest valid command.
    pub oversized: AtomicU64,
    /// Commands refused at arrival, per [`Rejection`] (in [`Rejection::ALL`] order), plus the
    /// iceoryx2 samples sent before this plant started, counted as [`Rejection::Stale`].
    rejected: [AtomicU64; Rejection::ALL.len()],
    /// Control requests carried out / refused (counted per protocol request).
    pub control_ok: AtomicU64,
    pub control_refused: AtomicU64,
    /// Subset of `control_refused`: beyond the control rate limit.
    pub control_rate_limited: AtomicU64,
    /// States not handed to zenoh because its I/O ring was full.
    pub states_dropped: AtomicU64,
    /// Decoded commands received per transport.
    pub zenoh_commands: AtomicU64,
    pub iox2_commands: AtomicU64,
    /// iceoryx2 send / notify failures.
    pub iox2_send_errors: AtomicU64,
}

fn inc(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

fn get(c: &AtomicU64) -> u64 {
    c.load(Ordering::Relaxed)
}

impl TransportCounters {
    /// Count a codec error: version mismatches apart, everything else as a decode failure.
    pub fn count_proto_error(&self, e: &aeroplant_proto::ProtoError) {
        match e {
            aeroplant_proto::ProtoError::VersionMismatch { .. } => inc(&self.rejected_version),
            _ => inc(&self.rejected_decode),
        }
    }

    /// Count a command refused at arrival.
    pub fn count_rejection(&self, r: Rejection) {
        if let Some(i) = Rejection::ALL.iter().position(|&x| x == r) {
            inc(&self.rejected[i]);
        }
    }

    /// Commands refused at arrival for `r`.
    pub fn rejected(&self, r: Rejection) -> u64 {
        Rejection::ALL.iter().position(|&x| x == r).map_or(0, |i| get(&self.rejected[i]))
    }
}

/// A random-enough 64-bit id per plant start (time, pid, address entropy).
pub fn new_boot_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(monotonic_ns());
    h.write_u32(std::process::id());
    if let Ok(d) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        h.write_u128(d.as_nanos());
    }
    h.finish() | 1
}

/// CLOCK_MONOTONIC, ns.
pub fn monotonic_ns() -> u64 {
    use crate::runtime::Clock;
    crate::runtime::MonotonicClock.now_ns()
}

/// Shared protocol context of one plant: Info, admission, counters, latest status.
#[derive(Debug)]
pub struct Wire {
    pub keys: PlantKeys,
    pub boot_id: u64,
    /// CLOCK_MONOTONIC when the plant started (iceoryx2 samples older than this are stale).
    pub start_ns: u64,
    pub dt_ns: u64,
    pub mode: Mode,
    pub info: Info,
    pub info_json: Vec<u8>,
    /// Rung on every admitted command and control request (wakes the lockstep wait).
    pub doorbell: std::sync::Arc<crate::runtime::Doorbell>,
    pub counters: TransportCounters,
    limits: Vec<ActuatorLimits>,
    last_step: AtomicU64,
    last_applied: AtomicU64,
    status: Mutex<Option<RuntimeStatus>>,
}

impl Wire {
    /// Sets the Info's fit summary (and re-encodes the Info reply).
    /// The flight condition at start (a plant that can move through its envelope).
    pub fn set_flight(&mut self, flight: Option<aeroplant_proto::FlightStatus>) -> Result<(), TransportError> {
        self.info.flight = flight;
        self.info_json = encode_json(&self.info).map_err(|e| TransportError::Setup(e.to_string()))?;
        Ok(())
    }

    pub fn set_fit(&mut self, fit: Option<aeroplant_proto::FitSummary>) -> Result<(), TransportError> {
        self.info.fit = fit;
        self.info_json = encode_json(&self.info).map_err(|e| TransportError::Setup(e.to_string()))?;
        Ok(())
    }

    /// Builds the context (and the Info) for `plant` run in `mode`, model hash `model_hash`.
    pub fn new(keys: PlantKeys, plant: &DiscretePlant, mode: Mode, model_hash: &str) -> Result<Self, TransportError> {
        let n_outputs = plant.outputs_signals().len();
        if n_outputs > MAX_VALUES {
            return Err(TransportError::Setup(format!(
                "the plant has {n_outputs} outputs; a State carries at most {MAX_VALUES}"
            )));
        }
        if plant.n_inputs() > PROTO_MAX_SURFACES {
            return Err(TransportError::Setup(format!(
                "the plant has {} surfaces; a Command carries at most {PROTO_MAX_SURFACES}",
                plant.n_inputs()
            )));
        }
        let dt_ns = crate::runtime::dt_ns(plant.dt_s());
        let info = crate::runtime::info::protocol_info(plant, keys.id.as_ref(), mode, model_hash);
        let info_json = encode_json(&info).map_err(|e| TransportError::Setup(e.to_string()))?;
        Ok(Self {
            keys,
            boot_id: new_boot_id(),
            start_ns: monotonic_ns(),
            dt_ns,
            mode,
            info,
            info_json,
            doorbell: crate::runtime::Doorbell::new(),
            counters: TransportCounters::default(),
            limits: plant.actuators().iter().map(|a| a.limits).collect(),
            last_step: AtomicU64::new(0),
            last_applied: AtomicU64::new(0),
            status: Mutex::new(None),
        })
    }

    /// Every sink calls this first in `publish` (idempotent), so admission sees the step and the
    /// applied seq of the newest state before any controller can.
    pub fn note_published(&self, s: &OutgoingState) {
        self.last_step.store(s.step_index, Ordering::Release);
        self.last_applied.store(s.cmd_seq_applied, Ordering::Release);
    }

    /// The step index of the newest published state.
    pub fn current_step(&self) -> u64 {
        self.last_step.load(Ordering::Acquire)
    }

    /// Admission of a decoded command at arrival: the runtime's [`admit`] rule against the newest
    /// published state (its applied seq, and in lockstep its step). A refusal is counted here.
    pub fn admit(
        &self,
        step_index: u64,
        seq: u64,
        t_send_ns: u64,
        deflections: &[f64],
    ) -> Result<IncomingCommand, Rejection> {
        let lockstep_step = (self.mode == Mode::Lockstep).then(|| self.current_step());
        let applied = self.last_applied.load(Ordering::Acquire);
        admit(deflections, seq, step_index, &self.limits, applied, lockstep_step)
            .map(|()| IncomingCommand::new(step_index, seq, t_send_ns, deflections))
            .inspect_err(|&r| self.counters.count_rejection(r))
    }

    /// Fills `out` (reusing its buffer) from a runtime state.
    pub fn to_state(&self, s: &OutgoingState, out: &mut State) {
        out.step_index = s.step_index;
        out.sim_time_ns = s.sim_time_ns;
        out.wall_time_ns = s.wall_time_ns;
        out.seq = s.seq;
        out.boot_id = self.boot_id;
        out.cmd_seq_applied = s.cmd_seq_applied;
        out.flags = s.flags;
        out.epoch = s.epoch;
        out.values.clear();
        out.values.extend_from_slice(&s.values()[..(s.n as usize).min(MAX_VALUES)]);
    }

    /// Fills an iceoryx2 sample (allocation-free).
    pub fn to_sample(&self, s: &OutgoingState, out: &mut StateSample) {
        let n = (s.n as usize).min(MAX_VALUES);
        out.version = PROTOCOL_VERSION;
        out.kind = aeroplant_proto::MessageKind::State.as_u16();
        out.pad0 = 0;
        out.step_index = s.step_index;
        out.sim_time_ns = s.sim_time_ns;
        out.wall_time_ns = s.wall_time_ns;
        out.seq = s.seq;
        out.boot_id = self.boot_id;
        out.cmd_seq_applied = s.cmd_seq_applied;
        out.flags = s.flags;
        out.epoch = s.epoch;
        out.len = n as u32;
        out.pad1 = 0;
        out.values[..n].copy_from_slice(&s.values[..n]);
    }

    /// Stores the runtime's latest status. Free-running and batch: non-blocking, skipped if a
    /// reader holds the lock right now (the next one, a few ticks later, lands). Lockstep:
    /// waits for the lock (a reader holds it only to copy the status out), so a status is never
    /// lost: the runtime stores it before it publishes the step's state, and a controller that
    /// asks for the status once that state arrived must see that step's counters. A lockstep plant
    /// has no wall-clock deadline to protect; a skipped store there left the previous step's
    /// counters in place until the next step, which after a controller's last step never comes.
    pub fn store_status(&self, s: &RuntimeStatus) {
        let slot = match self.mode {
            Mode::Lockstep => self.status.lock().ok(),
            _ => self.status.try_lock().ok(),
        };
        if let Some(mut g) = slot {
            *g = Some(*s);
        }
    }

    /// The protocol Status from the latest runtime status and the transport counters: each
    /// `rejected_*` counter is the runtime's plus the transports' of the same name.
    pub fn status(&self) -> Option<Status> {
        let rs = (*self.status.lock().ok()?)?;
        let c = &self.counters;
        let rc = &rs.commands;
        let both = |r: Rejection| rc.of(r) + c.rejected(r);
        let t = &rs.timing;
        Some(Status {
            plant_id: self.keys.id.to_string(),
            step_index: rs.step_index,
            sim_time_s: rs.sim_time_ns as f64 * 1e-9,
            mode: self.mode,
            paused: rs.paused,
            diverged: rs.diverged,
            watchdog_active: rs.watchdog_active,
            counters: Counters {
                commands_accepted: rc.commands_accepted,
                rejected_stale: both(Rejection::Stale),
                rejected_duplicate: both(Rejection::Duplicate),
                rejected_nonfinite: both(Rejection::NonFinite),
                rejected_length: both(Rejection::Length),
                rejected_range: both(Rejection::Range),
                rejected_decode: get(&c.rejected_decode),
                rejected_version: get(&c.rejected_version),
                rejected_future_step: both(Rejection::FutureStep),
                control_ok: get(&c.control_ok),
                control_refused: get(&c.control_refused),
                control_rate_limited: get(&c.control_rate_limited),
            },
            timing: Timing {
                lateness_p50_ns: t.lateness_ns.p50,
                lateness_p99_ns: t.lateness_ns.p99,
                lateness_p999_ns: t.lateness_ns.p999,
                lateness_max_ns: t.lateness_ns.max,
                deadline_misses: t.deadline_misses,
                overruns: t.overruns,
                host_stall_misses: t.host_stall_misses,
                compute_p50_ns: t.compute_ns.p50,
                compute_max_ns: t.compute_ns.max,
            },
            unstable_modes: self.info.unstable_modes.iter().map(|m| m.name.clone()).collect(),
            transport: Some(TransportStats {
                states_published: rs.states_published,
                states_dropped: get(&c.states_dropped),
                oversized: get(&c.oversized),
                zenoh_commands: get(&c.zenoh_commands),
                iox2_commands: get(&c.iox2_commands),
                iox2_send_errors: get(&c.iox2_send_errors),
                record_rows_dropped: rs.record_rows_dropped,
                watchdog_trips: rs.commands.watchdog_trips,
                epoch: rs.epoch,
                boot_id: self.boot_id,
            }),
            flight: rs.flight.as_ref().map(crate::runtime::envelope::flight_status),
        })
    }

    /// Status JSON (with its `transport` diagnostics).
    pub fn status_json(&self) -> Option<Vec<u8>> {
        encode_json(&self.status()?).ok()
    }
}

/// Several adapters behind the runtime's traits: commands from all of them (the highest seq
/// wins when two deliver in the same poll), states and statuses to all of them.
#[derive(Default)]
pub struct Fanout {
    pub sources: Vec<Box<dyn CommandSource>>,
    pub sinks: Vec<Box<dyn StateSink>>,
    /// Rung by every source on arrival (see [`crate::runtime::Doorbell`]); the lockstep wait
    /// parks on it.
    pub doorbell: Option<std::sync::Arc<crate::runtime::Doorbell>>,
}

impl Fanout {
    pub fn new() -> Self {
        Self::default()
    }
}

/// The command half of a [`Fanout`] (the runtime borrows commands and states separately).
pub struct FanoutCommands<'a>(pub &'a mut [Box<dyn CommandSource>], pub Option<&'a crate::runtime::Doorbell>);
/// The state half of a [`Fanout`].
pub struct FanoutStates<'a>(pub &'a mut [Box<dyn StateSink>]);

impl Fanout {
    /// Both halves, for [`crate::runtime::Io`].
    pub fn split(&mut self) -> (FanoutCommands<'_>, FanoutStates<'_>) {
        (FanoutCommands(&mut self.sources, self.doorbell.as_deref()), FanoutStates(&mut self.sinks))
    }
}

impl CommandSource for FanoutCommands<'_> {
    fn poll_latest(&mut self) -> Option<IncomingCommand> {
        let mut best: Option<IncomingCommand> = None;
        for s in self.0.iter_mut() {
            if let Some(c) = s.poll_latest() {
                if best.as_ref().is_none_or(|b| c.seq > b.seq) {
                    best = Some(c);
                }
            }
        }
        best
    }

    /// A source that can block on its own arrival event (iceoryx2, which relays the doorbell's
    /// rings to that event) is waited on directly; otherwise the doorbell.
    fn wait_for_arrival(&mut self, timeout_ns: u64) -> bool {
        if self.0.iter_mut().any(|s| s.wait_for_arrival(timeout_ns)) {
            return true;
        }
        match self.1 {
            Some(d) => {
                d.wait(std::time::Duration::from_nanos(timeout_ns));
                true
            }
            None => false,
        }
    }
}

impl StateSink for FanoutStates<'_> {
    fn publish(&mut self, s: &OutgoingState) {
        for k in self.0.iter_mut() {
            k.publish(s);
        }
    }
    fn publish_status(&mut self, s: &RuntimeStatus) {
        for k in self.0.iter_mut() {
            k.publish_status(s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;

    /// In lockstep a stored status is the one read next, however busy its readers are (a reader
    /// copying the status out while the runtime stores must delay the store, not drop it).
    #[test]
    fn lockstep_status_store_is_never_skipped_while_read() {
        use crate::plant::{synthetic::synthetic_aircraft, ActuatorSpec, PlantOptions};
        let syn = synthetic_aircraft(1, 0, &["elevator"], 1);
        let plant = DiscretePlant::new(&syn.model, &[ActuatorSpec::default()], PlantOptions::new(1e-3)).unwrap();
        let keys = PlantKeys::new("wire-test").unwrap();
        let wire = Arc::new(Wire::new(keys, &plant, Mode::Lockstep, "0").unwrap());
        let stop = Arc::new(AtomicBool::new(false));
        let readers: Vec<_> = (0..2)
            .map(|_| {
                let (w, s) = (wire.clone(), stop.clone());
                std::thread::spawn(move || {
                    while !s.load(Ordering::Relaxed) {
                        std::hint::black_box(w.status());
                    }
                })
            })
            .collect();
        for k in 1..=20_000u64 {
            wire.store_status(&RuntimeStatus { step_index: k, ..Default::default() });
            assert_eq!(wire.status().map(|s| s.step_index), Some(k), "the status of step {k} was dropped");
        }
        stop.store(true, Ordering::Relaxed);
        readers.into_iter().for_each(|r| r.join().unwrap());
    }
}
