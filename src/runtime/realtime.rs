//! Best-effort real-time setup of the calling thread: SCHED_FIFO, `mlockall`, CPU pinning and a
//! 1 ns timer slack (the default 50 µs slack would delay every absolute-time wake-up). Anything not permitted is skipped and
//! reported in **one** combined warning; nothing here is fatal.

/// What to try. Defaults: [`crate::defaults`] (SCHED_FIFO 80, no locking, no pinning);
/// [`RealtimeSettings::OFF`] tries nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimeSettings {
    pub sched_fifo: bool,
    /// SCHED_FIFO priority 1..=99.
    pub priority: i32,
    pub mlockall: bool,
    /// Pin the calling thread to this CPU.
    pub cpu: Option<usize>,
}

impl RealtimeSettings {
    /// Plain SCHED_OTHER, no locking, no pinning (tests and benches that measure without it).
    pub const OFF: RealtimeSettings =
        RealtimeSettings { sched_fifo: false, priority: crate::defaults::SCHED_PRIORITY, mlockall: false, cpu: None };
}

impl Default for RealtimeSettings {
    fn default() -> Self {
        use crate::defaults as d;
        Self { sched_fifo: d::SCHED_FIFO, priority: d::SCHED_PRIORITY, mlockall: d::MLOCKALL, cpu: None }
    }
}

/// What [`apply_realtime`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RealtimeReport {
    /// E.g. `["timer_slack=1ns", "SCHED_FIFO 80", "mlockall", "cpu 1"]`.
    pub applied: Vec<String>,
    /// At most one warning naming everything that could not be applied and why.
    pub warning: Option<String>,
}

fn errno_str() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Applies `s` to the **calling thread** (call it on the real-time thread before its loop).
/// Never fails; see [`RealtimeReport::warning`].
pub fn apply_realtime(s: &RealtimeSettings) -> RealtimeReport {
    let mut rep = RealtimeReport::default();
    let mut failed: Vec<String> = Vec::new();

    // Timer slack 1 ns: cuts median lateness of clock_nanosleep (SCHED_FIFO has 0 anyway).
    // SAFETY: prctl with integer arguments.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) } == 0 {
        rep.applied.push("timer_slack=1ns".into());
    }

    if let Some(cpu) = s.cpu {
        // SAFETY: cpu_set_t is plain data; CPU_SET bounds-checks against CPU_SETSIZE below.
        let ok = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if cpu >= libc::CPU_SETSIZE as usize {
                -1
            } else {
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
            }
        };
        if ok == 0 {
            rep.applied.push(format!("cpu {cpu}"));
        } else {
            failed.push(format!("pinning to cpu {cpu} ({})", errno_str()));
        }
    }

    if s.mlockall {
        // SAFETY: plain syscall.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            rep.applied.push("mlockall".into());
        } else {
            failed.push(format!("mlockall ({})", errno_str()));
        }
    }

    if s.sched_fifo {
        let p = libc::sched_param { sched_priority: s.priority };
        // SAFETY: pid 0 = calling thread on Linux; p is a valid sched_param.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } == 0 {
            rep.applied.push(format!("SCHED_FIFO {}", s.priority));
        } else {
            failed.push(format!("SCHED_FIFO {} ({}; needs CAP_SYS_NICE or RLIMIT_RTPRIO)", s.priority, errno_str()));
        }
    }

    if !failed.is_empty() {
        rep.warning = Some(format!("real-time setup incomplete, continuing without: {}", failed.join(", ")));
    }
    rep
}
