//! The command counters of the runtime and the reasons a command is refused, named as the
//! protocol's `Status.counters` (`rejected_stale`, ...): one word per counter from the wire to
//! the step. A leaf of the runtime: the command path ([`super::command`]) and the status
//! ([`super::io::RuntimeStatus`]) both use it.

/// Why a command was refused, one variant per protocol counter (`Status.counters`), in the
/// order [`admit`] checks them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Not one deflection per surface (`rejected_length`).
    Length,
    /// A NaN / inf deflection (`rejected_nonfinite`).
    NonFinite,
    /// A deflection outside the surface's position limits (`rejected_range`).
    Range,
    /// `seq` not greater than the last applied command's (`rejected_duplicate`).
    Duplicate,
    /// Lockstep: for a step before the current one (`rejected_stale`).
    Stale,
    /// Lockstep: for a step after the current one (`rejected_future_step`).
    FutureStep,
}

impl Rejection {
    /// Every rejection, in check order.
    pub const ALL: [Rejection; 6] = [
        Rejection::Length,
        Rejection::NonFinite,
        Rejection::Range,
        Rejection::Duplicate,
        Rejection::Stale,
        Rejection::FutureStep,
    ];

    /// The protocol counter this rejection is counted in.
    pub const fn counter_name(self) -> &'static str {
        match self {
            Rejection::Length => "rejected_length",
            Rejection::NonFinite => "rejected_nonfinite",
            Rejection::Range => "rejected_range",
            Rejection::Duplicate => "rejected_duplicate",
            Rejection::Stale => "rejected_stale",
            Rejection::FutureStep => "rejected_future_step",
        }
    }

    /// One line for people (offline simulation errors).
    pub const fn describe(self) -> &'static str {
        match self {
            Rejection::Length => "wrong number of deflections",
            Rejection::NonFinite => "non-finite deflection",
            Rejection::Range => "deflection outside the position limits",
            Rejection::Duplicate => "seq not greater than the last applied command's",
            Rejection::Stale => "command for a past step",
            Rejection::FutureStep => "command for a future step",
        }
    }
}

/// Command counters, named as the protocol's `Status.counters` (the transports count what
/// they refuse on arrival in the same names; the published counter is the sum).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CommandCounters {
    /// Commands offered to the runtime.
    pub received: u64,
    pub commands_accepted: u64,
    pub rejected_length: u64,
    pub rejected_nonfinite: u64,
    pub rejected_range: u64,
    pub rejected_duplicate: u64,
    pub rejected_stale: u64,
    pub rejected_future_step: u64,
    /// Times the watchdog fired (transitions into the watchdog state).
    pub watchdog_trips: u64,
}

impl CommandCounters {
    /// All rejected commands.
    pub fn rejected(&self) -> u64 {
        Rejection::ALL.iter().map(|&r| self.of(r)).sum()
    }

    /// The counter of `r`.
    pub fn of(&self, r: Rejection) -> u64 {
        match r {
            Rejection::Length => self.rejected_length,
            Rejection::NonFinite => self.rejected_nonfinite,
            Rejection::Range => self.rejected_range,
            Rejection::Duplicate => self.rejected_duplicate,
            Rejection::Stale => self.rejected_stale,
            Rejection::FutureStep => self.rejected_future_step,
        }
    }

    pub(crate) fn count(&mut self, r: Rejection) {
        let c = match r {
            Rejection::Length => &mut self.rejected_length,
            Rejection::NonFinite => &mut self.rejected_nonfinite,
            Rejection::Range => &mut self.rejected_range,
            Rejection::Duplicate => &mut self.rejected_duplicate,
            Rejection::Stale => &mut self.rejected_stale,
            Rejection::FutureStep => &mut self.rejected_future_step,
        };
        *c += 1;
    }
}
