//! Fixed-rate pacing on absolute deadlines: deadline_k = start + k·period, never
//! `sleep(period)`, so wake-up errors do not accumulate. How the pacer waits for a deadline is
//! the [`WaitStrategy`]; what happens when a tick is late by one period or more is the named
//! [`OverrunPolicy`].
//!
//! # Wait strategies
//!
//! A thread that sleeps a whole period is woken by a timer interrupt and the scheduler; on a
//! virtual machine the host adds its own timer and vCPU scheduling, and a long sleep wakes late
//! far more often than a short one (measured: `docs/pacing.md`). Hence three strategies:
//!
//! * [`WaitStrategy::Sleep`]: one absolute `clock_nanosleep` to the deadline (no CPU while
//!   waiting);
//! * [`WaitStrategy::SleepSpin`]: sleep to `margin` before the deadline, then spin on the
//!   clock (the CPU is busy for about `margin` per tick plus the sleep's own lateness);
//! * [`WaitStrategy::Slices`]: absolute sleeps of at most `slice` each until the deadline;
//! * [`WaitStrategy::SlicesSpin`]: slices to `margin` before the deadline, then spin (the short
//!   sleeps of `Slices` wake on time far more often than one long one, and the spin absorbs what
//!   lateness the last slice still has, at the CPU cost of the margin).
//!
//! **Host stalls.** Under `SleepSpin` and `SlicesSpin`, a tick whose thread was awake and
//! spinning before its deadline but still wakes late lost its CPU while running: no wait strategy
//! can hide that. Such a tick is flagged [`Tick::host_stall`] (the longest gap between two clock
//! reads of the spin is above [`HOST_STALL_GAP_NS`]), and counted apart from the misses a
//! strategy could avoid.

use super::clock::Clock;

/// A gap between two successive clock reads of a spin longer than this (a clock read costs
/// ~20-50 ns) means the thread was not running: the host (hypervisor, another task at a higher
/// priority, an interrupt storm) took the CPU.
pub const HOST_STALL_GAP_NS: u64 = 20_000;

/// How [`Pacer::wait`] waits for the next deadline (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// One absolute sleep to the deadline.
    Sleep,
    /// Sleep to `margin_ns` before the deadline, then spin.
    SleepSpin { margin_ns: u64 },
    /// Absolute sleeps of at most `slice_ns` until the deadline.
    Slices { slice_ns: u64 },
    /// Absolute sleeps of at most `slice_ns` until `margin_ns` before the deadline, then spin.
    /// The spin covers at most a quarter of the period ([`WaitStrategy::spin_margin_ns`]): this
    /// is the cheap strategy; a spin of a whole period is `SleepSpin` with that margin.
    SlicesSpin { slice_ns: u64, margin_ns: u64 },
}

impl WaitStrategy {
    /// Default `SleepSpin` margin, ns.
    pub const DEFAULT_MARGIN_NS: u64 = crate::defaults::SLEEP_SPIN_MARGIN_NS;
    /// Default `SlicesSpin` margin, ns (at most a quarter of the period is spun).
    pub const DEFAULT_SLICES_SPIN_MARGIN_NS: u64 = crate::defaults::SLICES_SPIN_MARGIN_NS;
    /// Default `Slices` and `SlicesSpin` slice, ns.
    pub const DEFAULT_SLICE_NS: u64 = crate::defaults::SLEEP_SLICE_NS;

    /// The spin margin used at `period_ns`: `SleepSpin`'s as given, `SlicesSpin`'s at most a
    /// quarter of the period, none otherwise.
    pub fn spin_margin_ns(&self, period_ns: u64) -> u64 {
        match *self {
            WaitStrategy::SleepSpin { margin_ns } => margin_ns,
            WaitStrategy::SlicesSpin { margin_ns, .. } => margin_ns.min(period_ns / 4),
            _ => 0,
        }
    }

    /// The configuration name: `sleep`, `sleep-spin`, `slices`, `slices-spin`.
    pub fn as_str(&self) -> &'static str {
        match self {
            WaitStrategy::Sleep => "sleep",
            WaitStrategy::SleepSpin { .. } => "sleep-spin",
            WaitStrategy::Slices { .. } => "slices",
            WaitStrategy::SlicesSpin { .. } => "slices-spin",
        }
    }
}

/// The parameters a [`WaitStrategy`] is built with, ns; `None` takes the strategy's default
/// ([`WaitStrategy::DEFAULT_SLICE_NS`], and the margin of the strategy that spins:
/// [`WaitStrategy::DEFAULT_MARGIN_NS`] or [`WaitStrategy::DEFAULT_SLICES_SPIN_MARGIN_NS`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WaitParams {
    /// `sleep_slice_us` of the configuration, in ns.
    pub slice_ns: Option<u64>,
    /// `spin_margin_us` of the configuration, in ns.
    pub margin_ns: Option<u64>,
}

impl WaitStrategy {
    /// The one table of the strategies: every strategy built with `params` (the defaults where
    /// `None`), in the order the configuration lists them; each one's name is [`as_str`](Self::as_str).
    pub fn all(params: WaitParams) -> [Self; 4] {
        let slice_ns = params.slice_ns.unwrap_or(Self::DEFAULT_SLICE_NS);
        [
            WaitStrategy::Sleep,
            WaitStrategy::SleepSpin { margin_ns: params.margin_ns.unwrap_or(Self::DEFAULT_MARGIN_NS) },
            WaitStrategy::Slices { slice_ns },
            WaitStrategy::SlicesSpin {
                slice_ns,
                margin_ns: params.margin_ns.unwrap_or(Self::DEFAULT_SLICES_SPIN_MARGIN_NS),
            },
        ]
    }

    /// The strategy a configuration word names, built with `params`.
    pub fn from_name_with(s: &str, params: WaitParams) -> Option<Self> {
        Self::all(params).into_iter().find(|w| w.as_str() == s)
    }

    /// The strategy a configuration word names, with the default slice and margins.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::from_name_with(s, WaitParams::default())
    }
}

impl Default for WaitStrategy {
    /// [`crate::defaults::WAIT`], chosen from the measurements in `docs/pacing.md`: on a virtual
    /// machine a whole-period sleep wakes late far more often than a short one, so the thread
    /// sleeps in 100 µs slices, and a spin over the last 100 µs (a quarter of the period at
    /// 10 kHz) absorbs what lateness the last slice has.
    fn default() -> Self {
        Self::from_name(crate::defaults::WAIT).expect("defaults::WAIT names a strategy")
    }
}

/// Absolute sleeps of at most `slice_ns` from `now` until `until`.
fn sleep_slices<C: Clock + ?Sized>(clock: &C, now: u64, until: u64, slice_ns: u64) {
    let mut t = now;
    while t < until {
        clock.sleep_until_ns(until.min(t.saturating_add(slice_ns.max(1))));
        t = clock.now_ns();
    }
}

/// The spin of the spinning strategies: true when the thread, awake before `deadline`, lost its
/// CPU while spinning (a host stall).
fn spin_to<C: Clock + ?Sized>(clock: &C, deadline: u64) -> bool {
    // Awake before the deadline: lateness beyond here is a stall while running.
    clock.now_ns() < deadline && clock.spin_until_ns(deadline) > HOST_STALL_GAP_NS
}

/// What to do when the loop wakes one or more whole periods late (a deadline miss).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OverrunPolicy {
    /// Drop the missed ticks: run once now, next deadline is the next grid point in the future.
    /// Simulated time then lags wall time by the skipped ticks (counted as `skipped`).
    Skip,
    /// Keep every tick: the missed ones run back to back without sleeping (JSBSim-style), so
    /// simulated time tracks wall time on average but outputs come in bursts. Bounded: when more
    /// than [`Pacer::max_catchup`] periods behind, the pacer re-anchors (counted as `skipped`).
    CatchUp,
    /// Stop the run with a fault on the first deadline miss.
    Fault,
}

impl OverrunPolicy {
    pub const ALL: [OverrunPolicy; 3] = [OverrunPolicy::Skip, OverrunPolicy::CatchUp, OverrunPolicy::Fault];

    /// The configuration word (`overrun_policy`).
    pub fn as_str(&self) -> &'static str {
        match self {
            OverrunPolicy::Skip => "skip",
            OverrunPolicy::CatchUp => "catch-up",
            OverrunPolicy::Fault => "fault",
        }
    }

    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.as_str() == s)
    }
}

impl Default for OverrunPolicy {
    /// [`crate::defaults::OVERRUN_POLICY`].
    fn default() -> Self {
        Self::from_name(crate::defaults::OVERRUN_POLICY).expect("defaults::OVERRUN_POLICY names a policy")
    }
}

/// One paced wake-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Grid index of the deadline this tick serves.
    pub index: u64,
    pub deadline_ns: u64,
    pub wake_ns: u64,
    /// wake − deadline (0 if early).
    pub lateness_ns: u64,
    /// Whole periods late (≥ 1 is a deadline miss).
    pub missed: u64,
    /// Grid ticks dropped before the next deadline (Skip policy, or a CatchUp re-anchor).
    pub skipped: u64,
    /// The lateness happened while the thread was running (see the module docs).
    pub host_stall: bool,
}

/// Result of [`Pacer::wait`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaceResult {
    Run(Tick),
    /// Deadline missed under [`OverrunPolicy::Fault`].
    Fault(Tick),
}

/// Absolute-deadline pacer.
#[derive(Debug, Clone)]
pub struct Pacer {
    period_ns: u64,
    start_ns: u64,
    next: u64,
    policy: OverrunPolicy,
    wait: WaitStrategy,
    /// CatchUp bound, in periods.
    pub max_catchup: u64,
}

impl Pacer {
    /// First deadline is `start_ns` (tick 0 runs immediately if that is now).
    pub fn new(period_ns: u64, start_ns: u64, policy: OverrunPolicy) -> Self {
        Self::with_wait(period_ns, start_ns, policy, WaitStrategy::default())
    }

    /// As [`new`](Self::new), waiting with `wait`.
    pub fn with_wait(period_ns: u64, start_ns: u64, policy: OverrunPolicy, wait: WaitStrategy) -> Self {
        assert!(period_ns > 0, "period must be > 0");
        Self { period_ns, start_ns, next: 0, policy, wait, max_catchup: 100 }
    }

    pub fn wait_strategy(&self) -> WaitStrategy {
        self.wait
    }

    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    pub fn policy(&self) -> OverrunPolicy {
        self.policy
    }

    /// Deadline of the next tick.
    pub fn next_deadline_ns(&self) -> u64 {
        self.start_ns + self.next * self.period_ns
    }

    /// Re-anchors the grid so that the next deadline is `t_ns` (after a pause, for instance).
    pub fn reanchor(&mut self, t_ns: u64) {
        self.start_ns = t_ns;
        self.next = 0;
    }

    /// Sleeps until the next deadline and applies the overrun policy.
    pub fn wait<C: Clock + ?Sized>(&mut self, clock: &C) -> PaceResult {
        let deadline = self.next_deadline_ns();
        let mut host_stall = false;
        let now = clock.now_ns();
        if now < deadline {
            match self.wait {
                WaitStrategy::Sleep => clock.sleep_until_ns(deadline),
                WaitStrategy::SleepSpin { margin_ns } => {
                    let spin_from = deadline.saturating_sub(margin_ns);
                    if now < spin_from {
                        clock.sleep_until_ns(spin_from);
                    }
                    host_stall = spin_to(clock, deadline);
                }
                WaitStrategy::Slices { slice_ns } => sleep_slices(clock, now, deadline, slice_ns),
                WaitStrategy::SlicesSpin { slice_ns, .. } => {
                    let margin_ns = self.wait.spin_margin_ns(self.period_ns);
                    sleep_slices(clock, now, deadline.saturating_sub(margin_ns), slice_ns);
                    host_stall = spin_to(clock, deadline);
                }
            }
        }
        let wake = clock.now_ns();
        let lateness = wake.saturating_sub(deadline);
        let missed = lateness / self.period_ns;
        let mut tick = Tick {
            index: self.next,
            deadline_ns: deadline,
            wake_ns: wake,
            lateness_ns: lateness,
            missed,
            skipped: 0,
            host_stall: host_stall && lateness > 0,
        };
        match self.policy {
            OverrunPolicy::Skip => {
                self.next += 1 + missed;
                tick.skipped = missed;
            }
            OverrunPolicy::CatchUp => {
                if missed > self.max_catchup {
                    self.next += 1 + missed;
                    tick.skipped = missed;
                } else {
                    self.next += 1;
                }
            }
            OverrunPolicy::Fault => {
                self.next += 1;
                if missed > 0 {
                    return PaceResult::Fault(tick);
                }
            }
        }
        PaceResult::Run(tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_strategy_table_names_each_strategy_once_with_its_defaults() {
        let all = WaitStrategy::all(WaitParams::default());
        let names: Vec<&str> = all.iter().map(|w| w.as_str()).collect();
        assert_eq!(names, ["sleep", "sleep-spin", "slices", "slices-spin"]);
        for w in all {
            assert_eq!(WaitStrategy::from_name(w.as_str()), Some(w));
        }
        assert_eq!(WaitStrategy::from_name("spin"), None);
        assert_eq!(
            WaitStrategy::from_name("slices-spin"),
            Some(WaitStrategy::SlicesSpin {
                slice_ns: WaitStrategy::DEFAULT_SLICE_NS,
                margin_ns: WaitStrategy::DEFAULT_SLICES_SPIN_MARGIN_NS
            })
        );
        let p = WaitParams { slice_ns: Some(7_000), margin_ns: Some(3_000) };
        assert_eq!(WaitStrategy::from_name_with("sleep-spin", p), Some(WaitStrategy::SleepSpin { margin_ns: 3_000 }));
        assert_eq!(WaitStrategy::from_name_with("slices", p), Some(WaitStrategy::Slices { slice_ns: 7_000 }));
        assert_eq!(
            WaitStrategy::from_name_with("slices-spin", WaitParams { slice_ns: None, margin_ns: Some(3_000) }),
            Some(WaitStrategy::SlicesSpin { slice_ns: WaitStrategy::DEFAULT_SLICE_NS, margin_ns: 3_000 })
        );
    }
}
