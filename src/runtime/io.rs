//! The interfaces the runtime drives, implemented by the transports (zenoh, iceoryx2) and by
//! the in-process [`loopback`] used in tests. Message types are fixed-capacity and `Copy`, so
//! the real-time loop never allocates to receive or publish.
//!
//! Conventions (the lockstep protocol of `proto/README.md`): a command with `step_index = k` is held over
//! [t_k, t_k+1); the state message with `step_index = k` carries the outputs at t_k = k·dt.
//! In lockstep the plant publishes the state k and then waits for the command k.

use super::fixed::FixedStr;
use super::stats::TimingSummary;

/// Most surfaces a command can carry: the protocol's cap (one cap from the wire to the step).
pub const MAX_SURFACES: usize = aeroplant_proto::MAX_SURFACES;
/// Most values a state message can carry (model outputs + `delta_<surface>`): the protocol's.
pub const MAX_OUTPUTS: usize = aeroplant_proto::MAX_VALUES;

/// A surface command (absolute deflections, rad, in the model's surface order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IncomingCommand {
    /// Step the command is for (checked in lockstep, informational otherwise).
    pub step_index: u64,
    /// Sender sequence number; must increase (stale and duplicate ones are discarded).
    pub seq: u64,
    /// Sender's CLOCK_MONOTONIC (same host) or sim time, ns.
    pub t_send_ns: u64,
    /// Number of deflections the sender sent (may exceed [`MAX_SURFACES`]; then it is rejected).
    pub n: u16,
    pub deflections: [f64; MAX_SURFACES],
}

impl IncomingCommand {
    pub fn new(step_index: u64, seq: u64, t_send_ns: u64, values: &[f64]) -> Self {
        let mut deflections = [0.0; MAX_SURFACES];
        let k = values.len().min(MAX_SURFACES);
        deflections[..k].copy_from_slice(&values[..k]);
        Self { step_index, seq, t_send_ns, n: values.len().min(u16::MAX as usize) as u16, deflections }
    }

    /// The carried deflections (at most [`MAX_SURFACES`]).
    pub fn values(&self) -> &[f64] {
        &self.deflections[..(self.n as usize).min(MAX_SURFACES)]
    }
}

/// State flag bits of [`OutgoingState::flags`]: the protocol's own (one set of bits from the
/// runtime to the wire).
pub use aeroplant_proto::flags;

/// A published plant state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutgoingState {
    /// Steps completed since the last reset; the values are the outputs at t = step_index · dt.
    pub step_index: u64,
    pub sim_time_ns: u64,
    /// Publication sequence number (from 0, +1 per message).
    pub seq: u64,
    /// Resets since the runtime started (`step_index` restarts at 0 with each).
    pub epoch: u32,
    /// Seq of the last applied command (0: none yet).
    pub cmd_seq_applied: u64,
    /// Bits of [`flags`].
    pub flags: u32,
    /// CLOCK_MONOTONIC at publication (free-running) or 0.
    pub wall_time_ns: u64,
    /// Number of valid entries in `values`.
    pub n: u16,
    /// Outputs in [`crate::plant::DiscretePlant::outputs_signals`] order.
    pub values: [f64; MAX_OUTPUTS],
}

impl Default for OutgoingState {
    fn default() -> Self {
        Self {
            step_index: 0,
            sim_time_ns: 0,
            seq: 0,
            epoch: 0,
            cmd_seq_applied: 0,
            flags: 0,
            wall_time_ns: 0,
            n: 0,
            values: [0.0; MAX_OUTPUTS],
        }
    }
}

impl OutgoingState {
    pub fn values(&self) -> &[f64] {
        &self.values[..self.n as usize]
    }
}

/// Where commands come from. Must not block (except in [`CommandSource::wait_for_arrival`]).
pub trait CommandSource {
    /// The newest command received since the last call, if any (latest wins; older pending
    /// ones are discarded by the source).
    fn poll_latest(&mut self) -> Option<IncomingCommand>;

    /// Lockstep idle: block until a command (or control request) may have arrived, or at most
    /// `timeout_ns` of wall time. Returns false without waiting when the source cannot be woken
    /// (the runtime then sleeps its idle interval and polls again).
    fn wait_for_arrival(&mut self, _timeout_ns: u64) -> bool {
        false
    }
}

/// Wakes the runtime's lockstep wait the moment a command or a control request arrives: the
/// transports [`ring`](Doorbell::ring) it from their receive paths (zenoh's subscriber callback,
/// the control broker), the real-time thread [`wait`](Doorbell::wait)s on it with a bounded
/// timeout, so a lost ring costs at most one timeout. Ringing is a flag plus `Thread::unpark`
/// (a futex wake when the thread is parked): no allocation, no lock.
///
/// When a transport lets the real-time thread block on its own arrival event (iceoryx2: the
/// thread waits on the command event's listener, so a shared-memory command costs one wake-up,
/// not a relay through a second thread), that transport installs a [`relay`](Doorbell::set_relay):
/// every ring then fires the transport's event instead, and the real-time thread has one thing
/// to wait on whatever woke it. The relay is held weakly: once the transport is dropped, rings
/// fall back to the unpark.
#[derive(Default)]
pub struct Doorbell {
    rung: std::sync::atomic::AtomicBool,
    waiter: std::sync::OnceLock<std::thread::Thread>,
    relay: std::sync::OnceLock<std::sync::Weak<dyn Fn() + Send + Sync>>,
}

impl std::fmt::Debug for Doorbell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Doorbell")
            .field("rung", &self.rung)
            .field("relayed", &self.relay.get().is_some_and(|w| w.strong_count() > 0))
            .finish()
    }
}

impl Doorbell {
    pub fn new() -> std::sync::Arc<Self> {
        std::sync::Arc::new(Self::default())
    }

    /// Makes the calling thread the one [`ring`](Self::ring) wakes (the first caller wins).
    pub fn register_current_thread(&self) {
        let _ = self.waiter.set(std::thread::current());
    }

    /// Routes every later ring through `relay` while it is alive (the first call wins; false
    /// when a relay was already set).
    pub fn set_relay(&self, relay: &std::sync::Arc<dyn Fn() + Send + Sync>) -> bool {
        self.relay.set(std::sync::Arc::downgrade(relay)).is_ok()
    }

    /// Something arrived.
    pub fn ring(&self) {
        use std::sync::atomic::Ordering;
        if let Some(relay) = self.relay.get().and_then(std::sync::Weak::upgrade) {
            relay();
            return;
        }
        if !self.rung.swap(true, Ordering::AcqRel) {
            if let Some(t) = self.waiter.get() {
                t.unpark();
            }
        }
    }

    /// Returns when rung (at once if rung since the last wait) or after `timeout`, consuming
    /// the ring. Spurious returns are possible; the caller polls and waits again.
    pub fn wait(&self, timeout: std::time::Duration) {
        use std::sync::atomic::Ordering;
        if self.rung.swap(false, Ordering::AcqRel) {
            return;
        }
        std::thread::park_timeout(timeout);
        self.rung.store(false, Ordering::Release);
    }
}

/// Where states go. Must not block; lossy is fine (states carry seq numbers).
pub trait StateSink {
    fn publish(&mut self, s: &OutgoingState);
    /// Periodic status (every [`crate::runtime::RuntimeSettings::status_every`] steps: by default
    /// at [`crate::defaults::STATUS_STORE_HZ`], every step in lockstep). Default: ignored.
    fn publish_status(&mut self, _s: &RuntimeStatus) {}
}

/// Control operations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlOp {
    /// Plant state to trim, command hold to trim, step index and simulated time back to 0,
    /// epoch + 1.
    ResetToTrim,
    /// Stop advancing the plant (states keep being published with [`flags::PAUSED`] in
    /// free-running mode).
    Pause,
    Resume,
    /// Initial condition through an output name (e.g. `theta`, `beta`, `eta_1`,
    /// `delta_aileron`); see [`crate::plant::DiscretePlant::set_state_by_output_name`].
    SetInitialCondition {
        name: FixedStr<64>,
        value: f64,
    },
    /// End the run (the runtime returns from `run`).
    Stop,
    /// Advance `steps` steps holding the current command: in lockstep (back to back) or while
    /// paused (one per tick); refused otherwise.
    Step {
        steps: u64,
    },
    /// Start a 1 − cos gust (gradient H in m, amplitude U in m/s TAS) at plant time `t0_s`
    /// (`None`: now); refused when the model has no such gust input.
    StartGust {
        axis: crate::disturbance::GustAxis,
        gradient_m: f64,
        amplitude_m_s: f64,
        t0_s: Option<f64>,
    },
    /// Move the flight condition to V (and altitude or ρ; neither: the case's density) at the
    /// given rates (None: the defaults); see [`crate::envelope::driver`]. Refused when the
    /// model has no family, the target is bad, its Mach is outside the tables, or (lockstep,
    /// batch) the stability policy refuses the model there.
    SetFlightCondition {
        v_m_s: f64,
        altitude_m: Option<f64>,
        rho_kg_m3: Option<f64>,
        rate_v_m_s2: Option<f64>,
        rate_altitude_m_s: Option<f64>,
        rate_rho_rel_s: Option<f64>,
    },
}

/// A control request with a caller-chosen id echoed in the reply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlRequest {
    pub id: u64,
    pub op: ControlOp,
}

/// Acknowledgement or refusal of a [`ControlRequest`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlReply {
    pub id: u64,
    pub accepted: bool,
    /// Why it was refused (empty when accepted), e.g. `unknown output name 'foo'`.
    pub reason: FixedStr<160>,
    /// Step index at which the operation took effect.
    pub step_index: u64,
}

/// Control channel: requests in, replies out. Must not block.
pub trait ControlSource {
    fn poll_request(&mut self) -> Option<ControlRequest>;
    fn reply(&mut self, r: &ControlReply);
}

/// A control source that never has requests.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoControl;

impl ControlSource for NoControl {
    fn poll_request(&mut self) -> Option<ControlRequest> {
        None
    }
    fn reply(&mut self, _r: &ControlReply) {}
}

/// A sink that drops everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct NullSink;

impl StateSink for NullSink {
    fn publish(&mut self, _s: &OutgoingState) {}
}

/// A command source that never has commands.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoCommands;

impl CommandSource for NoCommands {
    fn poll_latest(&mut self) -> Option<IncomingCommand> {
        None
    }
}

/// Copyable runtime status (also returned by [`crate::runtime::Runtime::status`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RuntimeStatus {
    pub step_index: u64,
    pub sim_time_ns: u64,
    pub epoch: u32,
    /// Current [`flags`] bits.
    pub flags: u32,
    pub paused: bool,
    pub diverged: bool,
    pub watchdog_active: bool,
    pub commands: super::counters::CommandCounters,
    pub controls_accepted: u64,
    pub controls_refused: u64,
    pub states_published: u64,
    pub record_rows_dropped: u64,
    pub timing: TimingSummary,
    /// The flight condition, when the plant can move through its envelope.
    pub flight: Option<super::envelope::FlightStatusRt>,
}

/// In-process loopback transport over wait-free SPSC rings (rtrb): for tests and for wiring a
/// controller into the same process. Capacities are fixed at creation; nothing allocates
/// afterwards.
pub mod loopback {
    use super::*;
    use rtrb::{Consumer, Producer, RingBuffer};

    /// Controller side of the command path.
    pub struct CommandTx {
        tx: Producer<IncomingCommand>,
        /// Commands that did not fit (ring full).
        pub dropped: u64,
    }

    impl CommandTx {
        /// Sends; returns false (and counts) if the ring is full.
        pub fn send(&mut self, c: IncomingCommand) -> bool {
            if self.tx.push(c).is_ok() {
                true
            } else {
                self.dropped += 1;
                false
            }
        }

        /// Commands sent but not yet taken by the plant side.
        pub fn pending(&self) -> usize {
            self.tx.buffer().capacity() - self.tx.slots()
        }
    }

    /// Plant side of the command path: drains the ring, keeps the newest.
    pub struct CommandRx {
        rx: Consumer<IncomingCommand>,
    }

    impl CommandSource for CommandRx {
        fn poll_latest(&mut self) -> Option<IncomingCommand> {
            let mut last = None;
            while let Ok(c) = self.rx.pop() {
                last = Some(c);
            }
            last
        }
    }

    /// A command ring of `capacity` messages.
    pub fn commands(capacity: usize) -> (CommandTx, CommandRx) {
        let (tx, rx) = RingBuffer::new(capacity.max(1));
        (CommandTx { tx, dropped: 0 }, CommandRx { rx })
    }

    /// Plant side of the state path.
    pub struct StateTx {
        tx: Producer<OutgoingState>,
        status: Producer<RuntimeStatus>,
        /// States that did not fit (lossy).
        pub dropped: u64,
    }

    impl StateSink for StateTx {
        fn publish(&mut self, s: &OutgoingState) {
            if self.tx.push(*s).is_err() {
                self.dropped += 1;
            }
        }
        fn publish_status(&mut self, s: &RuntimeStatus) {
            let _ = self.status.push(*s);
        }
    }

    /// Controller side of the state path.
    pub struct StateRx {
        rx: Consumer<OutgoingState>,
        status: Consumer<RuntimeStatus>,
    }

    impl StateRx {
        /// Oldest pending state.
        pub fn recv(&mut self) -> Option<OutgoingState> {
            self.rx.pop().ok()
        }
        /// Newest pending state, discarding older ones.
        pub fn recv_latest(&mut self) -> Option<OutgoingState> {
            let mut last = None;
            while let Ok(s) = self.rx.pop() {
                last = Some(s);
            }
            last
        }
        /// Newest pending status.
        pub fn recv_status(&mut self) -> Option<RuntimeStatus> {
            let mut last = None;
            while let Ok(s) = self.status.pop() {
                last = Some(s);
            }
            last
        }
    }

    /// A state ring of `capacity` messages (plus an 8-slot status ring).
    pub fn states(capacity: usize) -> (StateTx, StateRx) {
        let (tx, rx) = RingBuffer::new(capacity.max(1));
        let (stx, srx) = RingBuffer::new(8);
        (StateTx { tx, status: stx, dropped: 0 }, StateRx { rx, status: srx })
    }

    /// Controller side of the control channel.
    pub struct ControlClient {
        tx: Producer<ControlRequest>,
        rx: Consumer<ControlReply>,
    }

    impl ControlClient {
        pub fn request(&mut self, r: ControlRequest) -> bool {
            self.tx.push(r).is_ok()
        }
        pub fn reply(&mut self) -> Option<ControlReply> {
            self.rx.pop().ok()
        }
    }

    /// Plant side of the control channel.
    pub struct ControlServer {
        rx: Consumer<ControlRequest>,
        tx: Producer<ControlReply>,
    }

    impl ControlSource for ControlServer {
        fn poll_request(&mut self) -> Option<ControlRequest> {
            self.rx.pop().ok()
        }
        fn reply(&mut self, r: &ControlReply) {
            let _ = self.tx.push(*r);
        }
    }

    /// A control channel with `capacity` slots each way.
    pub fn control(capacity: usize) -> (ControlClient, ControlServer) {
        let (qtx, qrx) = RingBuffer::new(capacity.max(1));
        let (rtx, rrx) = RingBuffer::new(capacity.max(1));
        (ControlClient { tx: qtx, rx: rrx }, ControlServer { rx: qrx, tx: rtx })
    }
}

#[cfg(test)]
mod doorbell_tests {
    use super::Doorbell;
    use std::time::{Duration, Instant};

    #[test]
    fn a_ring_before_the_wait_returns_at_once() {
        let d = Doorbell::new();
        d.register_current_thread();
        d.ring();
        let t = Instant::now();
        d.wait(Duration::from_secs(30));
        assert!(t.elapsed() < Duration::from_secs(10), "a pending ring must not wait out the timeout");
        // Consumed: later waits are bounded by their timeout (one may return early on the
        // thread's leftover unpark token; the runtime then just polls again).
        for _ in 0..2 {
            let t = Instant::now();
            d.wait(Duration::from_millis(20));
            assert!(t.elapsed() < Duration::from_secs(10));
        }
    }

    #[test]
    fn a_ring_from_another_thread_wakes_the_parked_waiter() {
        let d = Doorbell::new();
        d.register_current_thread();
        let r = d.clone();
        let h = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            r.ring();
        });
        let t = Instant::now();
        d.wait(Duration::from_secs(30));
        assert!(t.elapsed() < Duration::from_secs(10), "woken by the ring, not by the 30 s timeout");
        h.join().unwrap();
    }

    #[test]
    fn a_live_relay_takes_the_rings_and_a_dropped_one_falls_back_to_the_unpark() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::Arc;
        let d = Doorbell::new();
        d.register_current_thread();
        let fired = Arc::new(AtomicUsize::new(0));
        let f = fired.clone();
        let relay: Arc<dyn Fn() + Send + Sync> = Arc::new(move || {
            f.fetch_add(1, Ordering::Relaxed);
        });
        assert!(d.set_relay(&relay));
        d.ring();
        d.ring();
        assert_eq!(fired.load(Ordering::Relaxed), 2);
        drop(relay);
        d.ring();
        assert_eq!(fired.load(Ordering::Relaxed), 2, "a dropped relay is not called");
        let t = Instant::now();
        d.wait(Duration::from_secs(30));
        assert!(t.elapsed() < Duration::from_secs(10), "the ring after the relay went set the flag");
    }
}
