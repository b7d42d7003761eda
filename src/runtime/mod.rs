//! The plant runtime: **owns time and threads**. It paces (or lock-steps) a
//! [`crate::plant::DiscretePlant`], holds and validates commands, applies control operations,
//! keeps timing statistics and hands rows to the recorder and states to the transports.
//!
//! The plant never reads a clock; everything time-related lives here. The real-time loop
//! ([`Runtime::run`]) does not allocate, block on I/O or log (one warning at start-up at most).
//!
//! * [`clock`]: the [`Clock`] trait, CLOCK_MONOTONIC and a mock.
//! * [`pacer`]: absolute-deadline pacing, the [`WaitStrategy`] and the [`OverrunPolicy`].
//! * [`realtime`]: SCHED_FIFO / mlockall / pinning, best effort.
//! * [`stats`]: fixed-memory lateness / compute histograms.
//! * [`command`]: the one command admission rule, latest-wins sample-and-hold, counters in the
//!   protocol's names, watchdog.
//! * [`io`]: the traits the transports implement ([`CommandSource`], [`StateSink`],
//!   [`ControlSource`]), fixed-capacity messages, and an in-process [`io::loopback`].
//! * [`engine`]: [`Runtime`] and its modes (free-running, lockstep, batch).
//! * [`envelope`](mod@envelope): a flight condition that moves while the plant runs (model
//!   updates inline in lockstep/batch, on a worker thread in free-running).
//! * [`info`](mod@info): the protocol `Info` of a plant (transports, recordings, live view).
//! * [`record`]: SPSC ring → writer thread → CSV + MCAP.
//! * [`simulate`](mod@simulate): offline runs with the same step code, doublet and CSV inputs.

pub mod clock;
pub mod command;
pub mod counters;
pub mod engine;
pub mod envelope;
pub mod fixed;
pub mod info;
pub mod io;
pub mod pacer;
pub mod realtime;
pub mod record;
pub mod simulate;
pub mod stats;

pub use clock::{Clock, MockClock, MonotonicClock};
pub use command::{admit, CommandCounters, CommandProcessor, Rejection, WatchdogPolicy, WatchdogSettings};
pub use engine::{dt_ns, Io, Mode, RunEnd, RunReport, Runtime, RuntimeError, RuntimeSettings};
pub use fixed::FixedStr;
pub use io::{
    CommandSource, ControlOp, ControlReply, ControlRequest, ControlSource, Doorbell, IncomingCommand, OutgoingState,
    RuntimeStatus, StateSink, MAX_OUTPUTS, MAX_SURFACES,
};
pub use pacer::{OverrunPolicy, PaceResult, Pacer, Tick, WaitParams, WaitStrategy, HOST_STALL_GAP_NS};
pub use realtime::{apply_realtime, RealtimeReport, RealtimeSettings};
pub use record::{start_recorder, RecordLayout, RecordProducer, RecordRow, RecorderHandle, RecorderSettings};
pub use simulate::{simulate, Doublet, DoubletInputs, InputTable, Inputs, SimError, SimOutput};
pub use stats::{Histogram, Percentiles, TimingStats, TimingSummary};
