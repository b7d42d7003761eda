//! Command handling: latest-wins sample-and-hold with validation, counters and a watchdog.
//!
//! Owns what the plant is commanded with, and the one rule that admits a command ([`admit`]):
//! one finite deflection per surface, each within the surface's position limits, a sequence
//! number greater than the last applied one, and in lockstep the current step. Rejected
//! commands change nothing but the counter of their [`Rejection`] (named as the protocol's
//! `Status.counters`). The applied deflections are held until the next applied command. If
//! none has been applied for the watchdog timeout, the [`WatchdogPolicy`] is applied and
//! [`CommandProcessor::watchdog_active`] is set (the `WATCHDOG` state flag) until a valid
//! command arrives.
//!
//! Times are whatever the runtime's time base is: CLOCK_MONOTONIC ns in free-running mode,
//! simulated ns in batch mode. Allocation-free after construction.

pub use super::counters::{CommandCounters, Rejection};
use super::io::{IncomingCommand, MAX_SURFACES};
use crate::plant::ActuatorLimits;

/// What the watchdog does when commands stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WatchdogPolicy {
    /// Keep the last accepted command (only the flag is raised).
    HoldLast,
    /// Command the trim deflections (the plant's equilibrium).
    ReturnToTrim,
    /// Command zero absolute deflection (clamped into the limits if 0 is outside them).
    Zero,
}

impl WatchdogPolicy {
    pub const ALL: [WatchdogPolicy; 3] = [WatchdogPolicy::HoldLast, WatchdogPolicy::ReturnToTrim, WatchdogPolicy::Zero];

    /// The configuration word (`[watchdog] policy`).
    pub fn as_str(&self) -> &'static str {
        match self {
            WatchdogPolicy::HoldLast => "hold-last",
            WatchdogPolicy::ReturnToTrim => "return-to-trim",
            WatchdogPolicy::Zero => "zero",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.as_str() == s)
    }
}

impl Default for WatchdogPolicy {
    /// [`crate::defaults::WATCHDOG_POLICY`].
    fn default() -> Self {
        Self::from_name(crate::defaults::WATCHDOG_POLICY).expect("defaults::WATCHDOG_POLICY names a policy")
    }
}

/// Watchdog configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WatchdogSettings {
    pub timeout_ns: u64,
    pub policy: WatchdogPolicy,
}

impl Default for WatchdogSettings {
    fn default() -> Self {
        use crate::defaults as d;
        Self { timeout_ns: (d::WATCHDOG_TIMEOUT_MS * 1e6).round() as u64, policy: WatchdogPolicy::default() }
    }
}

/// The one admission rule of a command, used where a command arrives (the transports, so a
/// bad command never displaces a good one in the latest-wins slot) and again where it is
/// applied (the runtime, which may have moved on since). Checks, in order: one deflection per
/// surface, all finite, each within its surface's position limits, `seq` greater than
/// `last_applied_seq` (0 = none yet, so seq starts at 1), and in lockstep
/// (`lockstep_step = Some(k)`) `step_index == k`. Allocation-free.
pub fn admit(
    deflections: &[f64],
    seq: u64,
    step_index: u64,
    limits: &[ActuatorLimits],
    last_applied_seq: u64,
    lockstep_step: Option<u64>,
) -> Result<(), Rejection> {
    if deflections.len() != limits.len() {
        return Err(Rejection::Length);
    }
    if deflections.iter().any(|x| !x.is_finite()) {
        return Err(Rejection::NonFinite);
    }
    if deflections.iter().zip(limits).any(|(&x, l)| !l.contains(x)) {
        return Err(Rejection::Range);
    }
    if seq <= last_applied_seq {
        return Err(Rejection::Duplicate);
    }
    match lockstep_step {
        Some(k) if step_index < k => Err(Rejection::Stale),
        Some(k) if step_index > k => Err(Rejection::FutureStep),
        _ => Ok(()),
    }
}

/// Latest-wins sample-and-hold of validated commands, with a watchdog.
#[derive(Debug, Clone)]
pub struct CommandProcessor {
    limits: Vec<ActuatorLimits>,
    trim: Vec<f64>,
    held: Vec<f64>,
    /// Seq of the last applied command (0: none yet).
    last_seq: u64,
    last_valid_ns: u64,
    watchdog: WatchdogSettings,
    active: bool,
    counters: CommandCounters,
}

impl CommandProcessor {
    /// Starts holding `trim`; the watchdog timer starts at `now_ns`.
    pub fn new(trim: &[f64], limits: &[ActuatorLimits], watchdog: WatchdogSettings, now_ns: u64) -> Self {
        assert_eq!(trim.len(), limits.len());
        Self {
            limits: limits.to_vec(),
            trim: trim.to_vec(),
            held: trim.to_vec(),
            last_seq: 0,
            last_valid_ns: now_ns,
            watchdog,
            active: false,
            counters: CommandCounters::default(),
        }
    }

    /// Number of surfaces.
    pub fn n(&self) -> usize {
        self.held.len()
    }

    fn offer_inner(&mut self, cmd: &IncomingCommand, lockstep_step: Option<u64>, now_ns: u64) -> Result<(), Rejection> {
        self.counters.received += 1;
        // A sender's count beyond the capacity is not visible in `values()`: refuse it here.
        let r = if cmd.n as usize > MAX_SURFACES {
            Err(Rejection::Length)
        } else {
            admit(cmd.values(), cmd.seq, cmd.step_index, &self.limits, self.last_seq, lockstep_step)
        };
        match r {
            Ok(()) => {
                self.held.copy_from_slice(cmd.values());
                self.last_seq = cmd.seq;
                self.last_valid_ns = now_ns;
                self.active = false;
                self.counters.commands_accepted += 1;
            }
            Err(e) => self.counters.count(e),
        }
        r
    }

    /// Free-running / batch: admits (see [`admit`]), counts, and on success holds the command.
    pub fn offer(&mut self, cmd: &IncomingCommand, now_ns: u64) -> Result<(), Rejection> {
        self.offer_inner(cmd, None, now_ns)
    }

    /// Lockstep: as [`offer`](Self::offer), and the command must be for `expected_step`.
    pub fn offer_lockstep(&mut self, cmd: &IncomingCommand, expected_step: u64, now_ns: u64) -> Result<(), Rejection> {
        self.offer_inner(cmd, Some(expected_step), now_ns)
    }

    /// Runs the watchdog at `now_ns`; returns whether it is active. On the transition into the
    /// stale state it applies the policy to the held command (once; the held value then stays).
    pub fn update_watchdog(&mut self, now_ns: u64) -> bool {
        if !self.active && now_ns.saturating_sub(self.last_valid_ns) > self.watchdog.timeout_ns {
            self.active = true;
            self.counters.watchdog_trips += 1;
            match self.watchdog.policy {
                WatchdogPolicy::HoldLast => {}
                WatchdogPolicy::ReturnToTrim => self.held.copy_from_slice(&self.trim),
                WatchdogPolicy::Zero => {
                    for (h, l) in self.held.iter_mut().zip(&self.limits) {
                        *h = 0.0f64.clamp(l.min, l.max);
                    }
                }
            }
        }
        self.active
    }

    /// Back to holding trim, watchdog timer restarted at `now_ns`. Seq tracking is kept (a
    /// reset does not make old commands valid again: `cmd_seq_applied` continues).
    pub fn reset_hold(&mut self, now_ns: u64) {
        self.held.copy_from_slice(&self.trim);
        self.last_valid_ns = now_ns;
        self.active = false;
    }

    /// The trim deflections moved (a flight condition that moves, see
    /// [`crate::envelope::driver`]): until the first command, and while the watchdog holds
    /// `return-to-trim`, the held command follows them. Allocation-free.
    pub fn follow_trim(&mut self, trim: &[f64]) {
        if trim.len() != self.trim.len() || self.trim == trim {
            return;
        }
        self.trim.copy_from_slice(trim);
        if self.last_seq == 0 || (self.active && self.watchdog.policy == WatchdogPolicy::ReturnToTrim) {
            self.held.copy_from_slice(trim);
        }
    }

    /// Restarts the watchdog timer (e.g. on resume from pause).
    pub fn touch(&mut self, now_ns: u64) {
        self.last_valid_ns = now_ns;
    }

    /// The command to apply this step.
    pub fn held(&self) -> &[f64] {
        &self.held
    }

    pub fn watchdog_active(&self) -> bool {
        self.active
    }

    /// Seq of the last applied command (0: none yet), the protocol's `cmd_seq_applied`.
    pub fn last_seq(&self) -> u64 {
        self.last_seq
    }

    pub fn counters(&self) -> CommandCounters {
        self.counters
    }

    pub fn watchdog(&self) -> WatchdogSettings {
        self.watchdog
    }
}
