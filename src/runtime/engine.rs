//! The runtime loop: owns time, the command hold, control operations, statistics and the
//! hand-off to recording and transports; drives a [`DiscretePlant`] one step at a time.
//!
//! # Modes
//!
//! * [`Mode::FreeRunning`]: paced on absolute CLOCK_MONOTONIC deadlines (one plant step per
//!   tick) with the configured [`OverrunPolicy`]; latest-wins commands; watchdog on wall time.
//! * [`Mode::Lockstep`]: the plant advances exactly one step per accepted command, which must
//!   carry `step_index` = the current step (others are rejected and counted as
//!   `rejected_stale` / `rejected_future_step`), or per step asked for by [`ControlOp::Step`].
//!   The runtime publishes state k, waits for command k, steps, publishes state k+1. While
//!   waiting it re-publishes the current state every `lockstep_republish_ns` so a lost message
//!   cannot deadlock the pair. Wall time never enters the plant: reruns are bit-identical.
//! * [`Mode::Batch`]: as fast as possible; latest-wins commands; the watchdog and every other
//!   time base is simulated time. Ends on divergence.
//!
//! The loop never allocates: messages are fixed-capacity, buffers are preallocated, control
//! replies use inline strings. Real-time setup (SCHED_FIFO, mlockall, pinning) is applied to
//! the thread that calls [`Runtime::run`] when configured; failures give one warning.
//!
//! Numbering is the protocol's: the step index (and simulated time, `step_index · dt`) counts
//! the steps since the last reset, which starts a new `epoch`; states, flags, counters and modes
//! are published under the protocol's names without translation.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};

use super::clock::Clock;
use super::command::{CommandProcessor, WatchdogSettings};
use super::fixed::FixedStr;
use super::io::{
    flags, CommandSource, ControlOp, ControlReply, ControlRequest, ControlSource, OutgoingState, RuntimeStatus,
    StateSink, MAX_OUTPUTS, MAX_SURFACES,
};
use super::pacer::{OverrunPolicy, PaceResult, Pacer, Tick, WaitStrategy};
use super::realtime::{apply_realtime, RealtimeSettings};
use super::record::RecordProducer;
use super::stats::TimingStats;
use crate::plant::GustInput;
use crate::plant::{DiscretePlant, IcError, StepOutcome};

/// How the plant is clocked: the protocol's mode (`free_running`, `lockstep`, `batch`).
pub use aeroplant_proto::Mode;

/// Runtime settings (the daemon builds them from `plant.toml`: [`crate::config::PlantSpec::runtime_settings`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuntimeSettings {
    pub mode: Mode,
    pub overrun_policy: OverrunPolicy,
    /// How free-running waits for each deadline.
    pub wait: WaitStrategy,
    pub watchdog: WatchdogSettings,
    /// Publish every N-th step (free-running, batch); lockstep publishes every step.
    pub state_decimation: u32,
    pub realtime: RealtimeSettings,
    /// Apply `realtime` to the calling thread in [`Runtime::run`] (free-running and lockstep).
    pub apply_realtime: bool,
    /// Lockstep / pause: idle sleep between polls when the command source cannot wake the
    /// runtime on arrival, ns.
    pub lockstep_idle_ns: u64,
    /// Lockstep: longest wait for a command when the source wakes the runtime on arrival (the
    /// bound on what a lost wake-up costs; watchdog and control requests are looked at after
    /// each wait), ns.
    pub lockstep_wait_ns: u64,
    /// Lockstep: re-publish the current state while waiting this often, ns (wall time).
    pub lockstep_republish_ns: u64,
    /// Store a status every this many ticks / steps. 0 (the default): at
    /// [`crate::defaults::STATUS_STORE_HZ`] of the step rate.
    pub status_every: u64,
    /// Control requests handled per tick at most.
    pub max_controls_per_tick: u32,
}

impl Default for RuntimeSettings {
    fn default() -> Self {
        Self {
            mode: crate::defaults::MODE,
            overrun_policy: OverrunPolicy::default(),
            wait: WaitStrategy::default(),
            watchdog: WatchdogSettings::default(),
            state_decimation: crate::defaults::STATE_DECIMATION,
            realtime: RealtimeSettings::default(),
            apply_realtime: true,
            lockstep_idle_ns: crate::defaults::LOCKSTEP_IDLE_NS,
            lockstep_wait_ns: crate::defaults::LOCKSTEP_WAIT_NS,
            lockstep_republish_ns: crate::defaults::LOCKSTEP_REPUBLISH_NS,
            status_every: 0,
            max_controls_per_tick: crate::defaults::MAX_CONTROLS_PER_TICK,
        }
    }
}

/// Runtime construction errors.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error("plant has {0} outputs; a state message carries at most {MAX_OUTPUTS}")]
    TooManyOutputs(usize),
    #[error("plant has {0} surfaces; a command carries at most {MAX_SURFACES}")]
    TooManySurfaces(usize),
    #[error("state_decimation must be ≥ 1")]
    Decimation,
    #[error("gust inputs: {0}")]
    Gust(String),
}

/// Periodic statuses refresh their timing percentiles this often (ticks); see `timing_cache`.
pub const TIMING_REFRESH_TICKS: u64 = 1000;

/// The transports the loop drives.
pub struct Io<'a> {
    pub commands: &'a mut dyn CommandSource,
    pub states: &'a mut dyn StateSink,
    pub control: &'a mut dyn ControlSource,
}

/// Why [`Runtime::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The external stop flag was set.
    StopFlag,
    /// A [`ControlOp::Stop`] was received.
    StopRequested,
    /// The step / tick limit was reached.
    Limit,
    /// A deadline was missed under [`OverrunPolicy::Fault`].
    Fault(Tick),
    /// Batch mode: the plant diverged.
    Diverged,
}

/// Result of [`Runtime::run`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    pub end: RunEnd,
    pub status: RuntimeStatus,
    /// Real-time setup warning, if any (also printed once to stderr).
    pub warnings: Vec<String>,
}

/// Nanoseconds of one step: round(dt · 1e9). Simulated time is step_index · dt_ns.
pub fn dt_ns(dt_s: f64) -> u64 {
    (dt_s * 1e9).round().max(1.0) as u64
}

/// The runtime: plant + command hold + clock + statistics.
pub struct Runtime<C: Clock> {
    plant: DiscretePlant,
    /// The gust inputs, when the model has gust axes (an empty schedule until disturbances are
    /// configured or a gust is started).
    gust: Option<GustInput>,
    clock: C,
    s: RuntimeSettings,
    cmd: CommandProcessor,
    stats: TimingStats,
    dt_ns: u64,
    step_index: u64,
    epoch: u32,
    /// Steps still to do for [`ControlOp::Step`] requests.
    pending_steps: u64,
    paused: bool,
    stop_requested: bool,
    last_outcome: StepOutcome,
    last_overrun: bool,
    state_seq: u64,
    y: Vec<f64>,
    out: Box<OutgoingState>,
    recorder: Option<RecordProducer>,
    controls_accepted: u64,
    controls_refused: u64,
    states_published: u64,
    ticks_since_status: u64,
    /// The timing percentiles of the periodic statuses and the tick count they were taken at:
    /// a percentile is a scan of the histograms, so it is refreshed every
    /// [`TIMING_REFRESH_TICKS`] ticks, not with every status (in lockstep a status follows
    /// every step). The counts in the status are always current; [`Runtime::status`] is fresh.
    timing_cache: (u64, super::stats::TimingSummary),
    warnings: Vec<String>,
    /// The moving flight condition, when the model has a family.
    envelope: Option<super::envelope::EnvelopeRt>,
}

impl<C: Clock> Runtime<C> {
    /// Takes ownership of the plant (at whatever state it is in) and the clock.
    pub fn new(plant: DiscretePlant, settings: RuntimeSettings, clock: C) -> Result<Self, RuntimeError> {
        if plant.n_outputs() > MAX_OUTPUTS {
            return Err(RuntimeError::TooManyOutputs(plant.n_outputs()));
        }
        if plant.n_inputs() > MAX_SURFACES {
            return Err(RuntimeError::TooManySurfaces(plant.n_inputs()));
        }
        if settings.state_decimation == 0 {
            return Err(RuntimeError::Decimation);
        }
        let mut s = settings;
        let dt = dt_ns(plant.dt_s());
        if s.status_every == 0 {
            s.status_every = (1e9 / (dt as f64 * crate::defaults::STATUS_STORE_HZ)).round().max(1.0) as u64;
        }
        let now = match s.mode {
            Mode::Batch => 0,
            _ => clock.now_ns(),
        };
        let limits: Vec<_> = plant.actuators().iter().map(|a| a.limits).collect();
        let cmd = CommandProcessor::new(plant.trim_command(), &limits, s.watchdog, now);
        let gust = if plant.gusts().is_empty() {
            None
        } else {
            let calm = crate::disturbance::Disturbances::new(plant.combined().airspeed_m_s, None)
                .map_err(|e| RuntimeError::Gust(e.to_string()))?;
            Some(GustInput::new(calm, plant.gusts(), plant.dt_s()).map_err(|e| RuntimeError::Gust(e.to_string()))?)
        };
        let y = plant.outputs().to_vec();
        let mut out = Box::<OutgoingState>::default();
        out.n = y.len() as u16;
        Ok(Self {
            gust,
            plant,
            clock,
            s,
            cmd,
            stats: TimingStats::default(),
            dt_ns: dt,
            step_index: 0,
            epoch: 0,
            pending_steps: 0,
            paused: false,
            stop_requested: false,
            last_outcome: StepOutcome::Ok,
            last_overrun: false,
            state_seq: 0,
            y,
            out,
            recorder: None,
            controls_accepted: 0,
            controls_refused: 0,
            states_published: 0,
            ticks_since_status: 0,
            timing_cache: (0, super::stats::TimingSummary::default()),
            warnings: Vec::new(),
            envelope: None,
        })
    }

    /// Lets the flight condition move (a schedule, `set_flight_condition`); `driver` was made
    /// for this plant. Free-running builds its models on a worker thread.
    pub fn set_envelope(&mut self, driver: crate::envelope::EnvelopeDriver) -> std::io::Result<()> {
        let threaded = self.s.mode == Mode::FreeRunning;
        self.envelope = Some(super::envelope::EnvelopeRt::new(driver, &self.plant, threaded)?);
        Ok(())
    }

    /// As [`set_envelope`](Self::set_envelope) with the runtime part made already (threaded
    /// exactly when the mode is free-running).
    pub fn set_envelope_rt(&mut self, e: super::envelope::EnvelopeRt) {
        self.envelope = Some(e);
    }

    pub fn envelope(&self) -> Option<&super::envelope::EnvelopeRt> {
        self.envelope.as_ref()
    }

    /// Flies the plant through `g` (turbulence and scheduled gusts) from t = 0: the plant's gust
    /// angles start at the sample at t = 0.
    pub fn set_gust_input(&mut self, g: GustInput) {
        self.plant.set_gust_angles(g.initial_angles());
        self.y.copy_from_slice(self.plant.outputs());
        self.gust = Some(g);
    }

    pub fn gust_input(&self) -> Option<&GustInput> {
        self.gust.as_ref()
    }

    /// Rows are pushed for every plant step from now on.
    pub fn attach_recorder(&mut self, r: RecordProducer) {
        self.recorder = Some(r);
    }

    /// Detaches the recorder (to finish it).
    pub fn take_recorder(&mut self) -> Option<RecordProducer> {
        self.recorder.take()
    }

    pub fn plant(&self) -> &DiscretePlant {
        &self.plant
    }

    /// Direct access (outside `run`), e.g. to set initial conditions before starting.
    pub fn plant_mut(&mut self) -> &mut DiscretePlant {
        &mut self.plant
    }

    pub fn clock(&self) -> &C {
        &self.clock
    }

    pub fn settings(&self) -> &RuntimeSettings {
        &self.s
    }

    pub fn step_index(&self) -> u64 {
        self.step_index
    }

    pub fn sim_time_ns(&self) -> u64 {
        self.step_index * self.dt_ns
    }

    pub fn dt_ns(&self) -> u64 {
        self.dt_ns
    }

    /// Latest outputs (as last published).
    pub fn outputs(&self) -> &[f64] {
        &self.y
    }

    pub fn stats(&self) -> &TimingStats {
        &self.stats
    }

    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    pub fn is_paused(&self) -> bool {
        self.paused
    }

    fn flags(&self) -> u32 {
        let mut f = 0;
        if self.cmd.watchdog_active() {
            f |= flags::WATCHDOG;
        }
        if self.last_overrun {
            f |= flags::OVERRUN;
        }
        match self.s.mode {
            Mode::Lockstep => f |= flags::LOCKSTEP,
            Mode::Batch => f |= flags::BATCH,
            Mode::FreeRunning => {}
        }
        if self.paused {
            f |= flags::PAUSED;
        }
        if self.plant.is_diverged() {
            f |= flags::DIVERGED;
        }
        if self.last_outcome == StepOutcome::Saturated {
            f |= flags::SATURATED;
        }
        f
    }

    /// Snapshot of counters and timing (computes percentiles; allocation-free).
    pub fn status(&self) -> RuntimeStatus {
        RuntimeStatus { timing: self.stats.summary(), ..self.status_counts() }
    }

    /// [`status`](Self::status) with the timing counts but without the percentiles (left at
    /// their default).
    fn status_counts(&self) -> RuntimeStatus {
        RuntimeStatus {
            step_index: self.step_index,
            sim_time_ns: self.sim_time_ns(),
            epoch: self.epoch,
            flags: self.flags(),
            paused: self.paused,
            diverged: self.plant.is_diverged(),
            watchdog_active: self.cmd.watchdog_active(),
            commands: self.cmd.counters(),
            controls_accepted: self.controls_accepted,
            controls_refused: self.controls_refused,
            states_published: self.states_published,
            record_rows_dropped: self.recorder.as_ref().map_or(0, |r| r.dropped()),
            timing: self.stats.summary_counts(),
            flight: self.envelope.as_ref().map(|e| e.status()),
        }
    }

    fn publish(&mut self, sink: &mut dyn StateSink) {
        let f = self.flags();
        let o = &mut *self.out;
        o.step_index = self.step_index;
        o.sim_time_ns = self.step_index * self.dt_ns;
        o.seq = self.state_seq;
        o.epoch = self.epoch;
        o.cmd_seq_applied = self.cmd.last_seq();
        o.flags = f;
        o.wall_time_ns = self.clock.now_ns();
        o.n = self.y.len() as u16;
        o.values[..self.y.len()].copy_from_slice(&self.y);
        sink.publish(o);
        self.state_seq += 1;
        self.states_published += 1;
    }

    fn maybe_status(&mut self, sink: &mut dyn StateSink) {
        self.ticks_since_status += 1;
        if self.ticks_since_status >= self.s.status_every {
            self.ticks_since_status = 0;
            let mut st = self.status_counts();
            let ticks = self.stats.ticks;
            if ticks < self.timing_cache.0
                || ticks - self.timing_cache.0 >= TIMING_REFRESH_TICKS
                || ticks < TIMING_REFRESH_TICKS
            {
                self.timing_cache = (ticks, self.stats.summary());
            }
            st.timing.lateness_ns = self.timing_cache.1.lateness_ns;
            st.timing.compute_ns = self.timing_cache.1.compute_ns;
            sink.publish_status(&st);
        }
    }

    /// One plant step with the held command; records the row.
    fn do_step(&mut self) -> StepOutcome {
        if let Some(env) = &mut self.envelope {
            let dt = self.plant.dt_s();
            let clock = &self.clock;
            env.before_step(self.step_index as f64 * dt, dt, &mut self.plant, self.gust.as_mut(), &|| clock.now_ns());
            self.cmd.follow_trim(self.plant.trim_command());
            if !env.driver.new_warnings.is_empty() {
                for w in env.take_warnings() {
                    if self.s.mode != Mode::FreeRunning {
                        eprintln!("aeroplant runtime: warning: {w}");
                    }
                    self.warnings.push(w);
                }
            }
        }
        let outcome = crate::plant::step_through(
            &mut self.plant,
            self.gust.as_mut(),
            self.step_index,
            self.cmd.held(),
            &mut self.y,
        );
        self.last_outcome = outcome;
        if matches!(outcome, StepOutcome::Ok | StepOutcome::Saturated) {
            self.step_index += 1;
            if let Some(r) = &mut self.recorder {
                r.push(self.step_index, self.step_index * self.dt_ns, self.cmd.held(), &self.y);
            }
        }
        outcome
    }

    /// Takes one step asked for by [`ControlOp::Step`], if any.
    fn take_pending_step(&mut self) -> bool {
        if self.pending_steps == 0 || self.plant.is_diverged() {
            self.pending_steps = 0;
            return false;
        }
        self.pending_steps -= 1;
        true
    }

    fn refuse(id: u64, step: u64, why: std::fmt::Arguments<'_>) -> ControlReply {
        let mut reason = FixedStr::<160>::new();
        let _ = reason.write_fmt(why);
        ControlReply { id, accepted: false, reason, step_index: step }
    }

    /// Applies one control request at time `now` (time base of the mode). Returns the reply and
    /// whether the plant state changed.
    pub fn apply_control(&mut self, req: &ControlRequest, now: u64) -> (ControlReply, bool) {
        let ok = ControlReply { id: req.id, accepted: true, reason: FixedStr::new(), step_index: self.step_index };
        let (reply, changed) = match req.op {
            ControlOp::ResetToTrim => {
                if let Some(env) = &mut self.envelope {
                    env.reset(&mut self.plant);
                    self.cmd.follow_trim(self.plant.trim_command());
                }
                self.plant.reset_to_trim();
                if let Some(g) = &mut self.gust {
                    g.reset();
                    self.plant.set_gust_angles(g.initial_angles());
                }
                self.y.copy_from_slice(self.plant.outputs());
                self.cmd.reset_hold(now);
                self.epoch = self.epoch.wrapping_add(1);
                self.step_index = 0;
                self.pending_steps = 0;
                self.last_outcome = StepOutcome::Ok;
                (ControlReply { step_index: 0, ..ok }, true)
            }
            ControlOp::Step { steps } => {
                if steps == 0 || steps > aeroplant_proto::MAX_CONTROL_STEPS {
                    let max = aeroplant_proto::MAX_CONTROL_STEPS;
                    (
                        Self::refuse(
                            req.id,
                            self.step_index,
                            format_args!("step: steps must be 1 to {max}, got {steps}"),
                        ),
                        false,
                    )
                } else if self.s.mode != Mode::Lockstep && !self.paused {
                    let m = self.s.mode;
                    (
                        Self::refuse(
                            req.id,
                            self.step_index,
                            format_args!("step: only in lockstep or while paused (the plant runs {m})"),
                        ),
                        false,
                    )
                } else if self.plant.is_diverged() {
                    (
                        Self::refuse(req.id, self.step_index, format_args!("step: the plant diverged; reset first")),
                        false,
                    )
                } else {
                    self.pending_steps = self.pending_steps.saturating_add(steps);
                    (ok, false)
                }
            }
            ControlOp::Pause => {
                self.paused = true;
                (ok, false)
            }
            ControlOp::StartGust { axis, gradient_m, amplitude_m_s, t0_s } => {
                let t_now = self.step_index as f64 * self.plant.dt_s();
                let t0 = t0_s.unwrap_or(t_now);
                match &mut self.gust {
                    None => (
                        Self::refuse(
                            req.id,
                            self.step_index,
                            format_args!("gust: the model has no gust inputs (no [aero.gust] columns in its case)"),
                        ),
                        false,
                    ),
                    Some(_) if t0 < t_now => (
                        Self::refuse(
                            req.id,
                            self.step_index,
                            format_args!("gust: t0_s = {t0} s is before the plant time {t_now} s"),
                        ),
                        false,
                    ),
                    Some(g) => match crate::disturbance::OneMinusCosine::new(axis, gradient_m, amplitude_m_s, t0) {
                        Err(e) => (Self::refuse(req.id, self.step_index, format_args!("gust: {e}")), false),
                        Ok(gust) => match g.schedule(gust) {
                            Ok(()) => (ok, false),
                            Err(e) => (Self::refuse(req.id, self.step_index, format_args!("gust: {e}")), false),
                        },
                    },
                }
            }
            ControlOp::SetFlightCondition {
                v_m_s,
                altitude_m,
                rho_kg_m3,
                rate_v_m_s2,
                rate_altitude_m_s,
                rate_rho_rel_s,
            } => self.set_flight_condition(
                req.id,
                v_m_s,
                altitude_m,
                rho_kg_m3,
                [rate_v_m_s2, rate_altitude_m_s, rate_rho_rel_s],
            ),
            ControlOp::Resume => {
                self.paused = false;
                // Steps asked for while paused do not outlive the pause (free-running).
                if self.s.mode != Mode::Lockstep {
                    self.pending_steps = 0;
                }
                self.cmd.touch(now);
                (ok, false)
            }
            ControlOp::Stop => {
                self.stop_requested = true;
                (ok, false)
            }
            ControlOp::SetInitialCondition { name, value } => {
                match self.plant.set_state_by_output_name(name.as_str(), value) {
                    Ok(()) => {
                        self.y.copy_from_slice(self.plant.outputs());
                        (ok, true)
                    }
                    Err(e) => {
                        let n = name.as_str();
                        let r = match e {
                            IcError::UnknownOutput => {
                                Self::refuse(req.id, self.step_index, format_args!("set_ic: unknown output name '{n}'"))
                            }
                            IcError::OutOfLimits { min, max } => Self::refuse(
                                req.id,
                                self.step_index,
                                format_args!("set_ic '{n}': {value} outside the position limits [{min}, {max}]"),
                            ),
                            e => Self::refuse(req.id, self.step_index, format_args!("set_ic '{n}' = {value}: {e}")),
                        };
                        (r, false)
                    }
                }
            }
        };
        if reply.accepted {
            self.controls_accepted += 1;
        } else {
            self.controls_refused += 1;
        }
        (reply, changed)
    }

    fn set_flight_condition(
        &mut self,
        id: u64,
        v_m_s: f64,
        altitude_m: Option<f64>,
        rho_kg_m3: Option<f64>,
        rates: [Option<f64>; 3],
    ) -> (ControlReply, bool) {
        use crate::envelope::{Air, Move, PointSpec};
        let step = self.step_index;
        let deterministic = self.s.mode != Mode::FreeRunning;
        let Some(env) = &mut self.envelope else {
            return (
                Self::refuse(
                    id,
                    step,
                    format_args!(
                        "set_flight_condition: the model artifact has no model family (assemble it again with this version)"
                    ),
                ),
                false,
            );
        };
        let air = match (altitude_m, rho_kg_m3) {
            (Some(_), Some(_)) => {
                return (
                    Self::refuse(
                        id,
                        step,
                        format_args!("set_flight_condition: give altitude_m or rho_kg_m3, not both"),
                    ),
                    false,
                )
            }
            (Some(h), None) => Air::AltitudeM(h),
            (None, Some(r)) => Air::RhoKgM3(r),
            (None, None) => Air::Case,
        };
        let target = PointSpec { v_m_s, air };
        let mv = Move { target, rate_v_m_s2: rates[0], rate_altitude_m_s: rates[1], rate_rho_rel_s: rates[2] };
        // Lockstep and batch check the policy at the target before moving (the build is not
        // on a real-time thread there).
        if deterministic {
            match target.resolve(&env.driver.builder.family.case.flight) {
                Err(e) => return (Self::refuse(id, step, format_args!("set_flight_condition: {e}")), false),
                Ok(c) => {
                    if let Err(e) = env.driver.builder.build(&c, env.driver.model_condition(), None) {
                        return (Self::refuse(id, step, format_args!("set_flight_condition: {e}")), false);
                    }
                }
            }
        }
        match env.driver.set_move(mv) {
            Ok(()) => (ControlReply { id, accepted: true, reason: FixedStr::new(), step_index: step }, false),
            Err(e) => (Self::refuse(id, step, format_args!("set_flight_condition: {e}")), false),
        }
    }

    fn process_controls(&mut self, io: &mut Io<'_>, now: u64) -> bool {
        let mut changed = false;
        for _ in 0..self.s.max_controls_per_tick {
            let Some(req) = io.control.poll_request() else { break };
            let (reply, c) = self.apply_control(&req, now);
            changed |= c;
            io.control.reply(&reply);
        }
        changed
    }

    fn rt_setup(&mut self) {
        let r = &self.s.realtime;
        if self.s.apply_realtime && self.s.mode != Mode::Batch && (r.sched_fifo || r.mlockall || r.cpu.is_some()) {
            let rep = apply_realtime(r);
            if let Some(w) = rep.warning {
                eprintln!("aeroplant runtime: warning: {w}");
                self.warnings.push(w);
            }
        }
    }

    /// Runs until `stop` is set, a Stop control arrives, `max_steps` plant steps (lockstep,
    /// batch) / ticks (free-running) have been done in this call, or a fault. Publishes the
    /// current state first.
    pub fn run(&mut self, io: &mut Io<'_>, stop: &AtomicBool, max_steps: Option<u64>) -> RunReport {
        self.rt_setup();
        self.stop_requested = false;
        // The watchdog timeout counts from the start of the run (not from construction).
        let now = if self.s.mode == Mode::Batch { self.sim_time_ns() } else { self.clock.now_ns() };
        self.cmd.touch(now);
        self.publish(io.states);
        let end = match self.s.mode {
            Mode::FreeRunning => self.run_free(io, stop, max_steps),
            Mode::Lockstep => self.run_lockstep(io, stop, max_steps),
            Mode::Batch => self.run_batch(io, stop, max_steps),
        };
        let st = self.status();
        io.states.publish_status(&st);
        RunReport { end, status: st, warnings: self.warnings.clone() }
    }

    fn run_free(&mut self, io: &mut Io<'_>, stop: &AtomicBool, max: Option<u64>) -> RunEnd {
        let period = self.dt_ns;
        let mut pacer = Pacer::with_wait(period, self.clock.now_ns(), self.s.overrun_policy, self.s.wait);
        let mut ticks = 0u64;
        loop {
            if stop.load(Ordering::Relaxed) {
                return RunEnd::StopFlag;
            }
            if max.is_some_and(|m| ticks >= m) {
                return RunEnd::Limit;
            }
            let tick = match pacer.wait(&self.clock) {
                PaceResult::Run(t) => t,
                PaceResult::Fault(t) => {
                    self.stats.ticks += 1;
                    self.stats.deadline_misses += 1;
                    self.stats.lateness.record(t.lateness_ns);
                    return RunEnd::Fault(t);
                }
            };
            ticks += 1;
            self.free_tick(io, &tick);
            if self.stop_requested {
                return RunEnd::StopRequested;
            }
        }
    }

    /// One free-running tick after the pacer woke (public for custom loops and tests).
    pub fn free_tick(&mut self, io: &mut Io<'_>, tick: &Tick) {
        let st = &mut self.stats;
        st.ticks += 1;
        st.lateness.record(tick.lateness_ns);
        if tick.missed > 0 {
            st.deadline_misses += 1;
            if tick.host_stall {
                st.host_stall_misses += 1;
            }
        }
        st.skipped += tick.skipped;
        let now = tick.wake_ns;
        self.process_controls(io, now);
        if let Some(c) = io.commands.poll_latest() {
            let _ = self.cmd.offer(&c, now);
        }
        self.cmd.update_watchdog(now);
        let stepping = if self.paused { self.take_pending_step() } else { true };
        if stepping && !self.plant.is_diverged() {
            self.do_step();
        }
        if tick.index.is_multiple_of(self.s.state_decimation as u64) {
            self.publish(io.states);
        }
        self.maybe_status(io.states);
        let end = self.clock.now_ns();
        self.stats.compute.record(end.saturating_sub(tick.wake_ns));
        self.last_overrun = end.saturating_sub(tick.deadline_ns) > self.dt_ns;
        if self.last_overrun {
            self.stats.overruns += 1;
        }
    }

    fn run_lockstep(&mut self, io: &mut Io<'_>, stop: &AtomicBool, max: Option<u64>) -> RunEnd {
        let mut steps = 0u64;
        let mut last_pub = self.clock.now_ns();
        loop {
            if stop.load(Ordering::Relaxed) {
                return RunEnd::StopFlag;
            }
            if max.is_some_and(|m| steps >= m) {
                return RunEnd::Limit;
            }
            let now = self.clock.now_ns();
            if self.process_controls(io, now) {
                self.publish(io.states);
                last_pub = now;
            }
            if self.stop_requested {
                return RunEnd::StopRequested;
            }
            // A step asked for by ControlOp::Step, else one for an admitted command.
            let step = self.take_pending_step() || {
                let polled = if self.paused { None } else { io.commands.poll_latest() };
                match polled {
                    Some(c) => self.cmd.offer_lockstep(&c, self.step_index, now).is_ok(),
                    None => {
                        self.lockstep_idle(io, now, &mut last_pub);
                        false
                    }
                }
            };
            if !step {
                continue;
            }
            self.stats.ticks += 1;
            self.do_step();
            steps += 1;
            // The status first: a controller that asks for it as soon as this state arrives
            // sees the counters of this step (the stored status is only replaced between
            // queries, so storing it after the state could leave the previous one there).
            self.maybe_status(io.states);
            self.publish(io.states);
            let end = self.clock.now_ns();
            last_pub = end;
            self.stats.compute.record(end.saturating_sub(now));
        }
    }

    /// Lockstep with nothing to step: watchdog, keep-alive re-publication, then wait.
    fn lockstep_idle(&mut self, io: &mut Io<'_>, now: u64, last_pub: &mut u64) {
        self.cmd.update_watchdog(now);
        if now.saturating_sub(*last_pub) >= self.s.lockstep_republish_ns {
            self.publish(io.states);
            *last_pub = now;
        }
        // Woken on arrival when the transports can ring (bounded by `lockstep_wait_ns`);
        // else a short sleep and poll.
        if self.paused || !io.commands.wait_for_arrival(self.s.lockstep_wait_ns) {
            self.clock.sleep_until_ns(now + self.s.lockstep_idle_ns);
        }
    }

    fn run_batch(&mut self, io: &mut Io<'_>, stop: &AtomicBool, max: Option<u64>) -> RunEnd {
        let mut steps = 0u64;
        loop {
            if stop.load(Ordering::Relaxed) {
                return RunEnd::StopFlag;
            }
            if max.is_some_and(|m| steps >= m) {
                return RunEnd::Limit;
            }
            let t0 = self.clock.now_ns();
            let now = self.sim_time_ns();
            self.process_controls(io, now);
            if self.stop_requested {
                return RunEnd::StopRequested;
            }
            if let Some(c) = io.commands.poll_latest() {
                let _ = self.cmd.offer(&c, now);
            }
            self.cmd.update_watchdog(now);
            self.stats.ticks += 1;
            if self.paused && !self.take_pending_step() {
                self.clock.sleep_until_ns(t0 + self.s.lockstep_idle_ns);
                continue;
            }
            if self.do_step() == StepOutcome::Diverged {
                self.publish(io.states);
                return RunEnd::Diverged;
            }
            steps += 1;
            if self.step_index.is_multiple_of(self.s.state_decimation as u64) {
                self.publish(io.states);
            }
            self.maybe_status(io.states);
            self.stats.compute.record(self.clock.now_ns().saturating_sub(t0));
        }
    }
}
