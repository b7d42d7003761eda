//! Monotonic time for the runtime: a [`Clock`] trait, the real [`MonotonicClock`]
//! (CLOCK_MONOTONIC, absolute-deadline `clock_nanosleep`), and a [`MockClock`] for tests.
//!
//! Only the runtime reads clocks; the plant never does.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Monotonic nanoseconds plus an absolute-deadline sleep.
pub trait Clock {
    /// Monotonic time, ns.
    fn now_ns(&self) -> u64;
    /// Sleeps until the absolute monotonic time `t_ns` (returns at once if it is past).
    fn sleep_until_ns(&self, t_ns: u64);
    /// Busy-waits until `t_ns` (the last stretch of [`WaitStrategy::SleepSpin`]); returns the
    /// longest gap between two successive clock reads while spinning, ns (a gap far above the
    /// read cost means the thread lost its CPU: a host stall). Default: sleep, gap 0.
    ///
    /// [`WaitStrategy::SleepSpin`]: super::pacer::WaitStrategy::SleepSpin
    fn spin_until_ns(&self, t_ns: u64) -> u64 {
        self.sleep_until_ns(t_ns);
        0
    }
}

/// CLOCK_MONOTONIC via `clock_gettime`; sleeps with
/// `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`, retried on EINTR (absolute deadlines do
/// not drift when a signal interrupts the sleep).
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

fn ns_to_timespec(t: u64) -> libc::timespec {
    libc::timespec { tv_sec: (t / 1_000_000_000) as libc::time_t, tv_nsec: (t % 1_000_000_000) as libc::c_long }
}

impl Clock for MonotonicClock {
    #[inline]
    fn now_ns(&self) -> u64 {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
    }

    fn sleep_until_ns(&self, t_ns: u64) {
        let ts = ns_to_timespec(t_ns);
        loop {
            // SAFETY: valid timespec; remain may be null with TIMER_ABSTIME.
            let rc =
                unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
            // clock_nanosleep returns the error number directly (not via errno).
            if rc != libc::EINTR {
                break;
            }
        }
    }

    fn spin_until_ns(&self, t_ns: u64) -> u64 {
        let mut last = self.now_ns();
        let mut gap = 0;
        while last < t_ns {
            std::hint::spin_loop();
            let now = self.now_ns();
            gap = gap.max(now - last);
            last = now;
        }
        gap
    }
}

#[derive(Debug, Default)]
struct MockInner {
    now: AtomicU64,
    per_read: AtomicU64,
    overshoot: AtomicU64,
    one_shot: AtomicU64,
    spin_stall: AtomicU64,
}

/// A manually driven clock for tests. Cloning shares the same time.
///
/// * `sleep_until_ns(t)` jumps time to `max(now, t) + overshoot (+ one-shot delay)` and yields
///   the thread (so busy loops on a mock clock do not starve a peer thread).
/// * `set_per_read_advance(d)`: every `now_ns()` read advances time by `d` (models compute time).
/// * `delay_next_sleep(d)`: the next sleep wakes `d` late (models a preemption / stall).
/// * `spin_until_ns(t)` jumps time to `max(now, t)` exactly (a spin has no wake-up error);
///   `stall_next_spin(d)`: the next spin loses its CPU for `d` (ends `d` late, gap `d`: a host
///   stall).
#[derive(Debug, Clone, Default)]
pub struct MockClock {
    inner: Arc<MockInner>,
}

impl MockClock {
    pub fn new(start_ns: u64) -> Self {
        let c = Self::default();
        c.set(start_ns);
        c
    }
    pub fn set(&self, t_ns: u64) {
        self.inner.now.store(t_ns, Ordering::SeqCst);
    }
    pub fn advance(&self, d_ns: u64) {
        self.inner.now.fetch_add(d_ns, Ordering::SeqCst);
    }
    pub fn set_per_read_advance(&self, d_ns: u64) {
        self.inner.per_read.store(d_ns, Ordering::SeqCst);
    }
    pub fn set_sleep_overshoot(&self, d_ns: u64) {
        self.inner.overshoot.store(d_ns, Ordering::SeqCst);
    }
    pub fn delay_next_sleep(&self, d_ns: u64) {
        self.inner.one_shot.store(d_ns, Ordering::SeqCst);
    }
    pub fn stall_next_spin(&self, d_ns: u64) {
        self.inner.spin_stall.store(d_ns, Ordering::SeqCst);
    }
    /// Current time without the per-read advance.
    pub fn peek_ns(&self) -> u64 {
        self.inner.now.load(Ordering::SeqCst)
    }
}

impl Clock for MockClock {
    fn now_ns(&self) -> u64 {
        let d = self.inner.per_read.load(Ordering::SeqCst);
        self.inner.now.fetch_add(d, Ordering::SeqCst) + d
    }

    fn sleep_until_ns(&self, t_ns: u64) {
        let extra = self.inner.overshoot.load(Ordering::SeqCst) + self.inner.one_shot.swap(0, Ordering::SeqCst);
        let now = self.inner.now.load(Ordering::SeqCst);
        self.inner.now.store(now.max(t_ns) + extra, Ordering::SeqCst);
        std::thread::yield_now();
    }

    fn spin_until_ns(&self, t_ns: u64) -> u64 {
        let stall = self.inner.spin_stall.swap(0, Ordering::SeqCst);
        let now = self.inner.now.load(Ordering::SeqCst);
        self.inner.now.store(now.max(t_ns) + stall, Ordering::SeqCst);
        std::thread::yield_now();
        stall
    }
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now_ns(&self) -> u64 {
        (**self).now_ns()
    }
    fn sleep_until_ns(&self, t_ns: u64) {
        (**self).sleep_until_ns(t_ns)
    }
    fn spin_until_ns(&self, t_ns: u64) -> u64 {
        (**self).spin_until_ns(t_ns)
    }
}
