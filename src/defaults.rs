//! Every default of the plant side, once, with its reason: what `aeroplant run`, `simulate`,
//! `fmu`, the Foxglove bridge and the benches get for a key of `plant.toml` (or a flag) that is
//! not given. [`crate::config`] fills a [`crate::config::PlantSpec`] from these and nothing else;
//! the runtime's, the recorder's and the transports' `Default` impls use the same constants, so
//! a default cannot differ between the file, the library and the daemon.
//!
//! The model side (fit range, weights, lag counts, the gate's thresholds) has its own single
//! place: [`crate::spec`] and [`crate::rfa::policy`].
//!
//! A leaf module (it imports nothing of the crate): the runtime, the plant and the transports
//! depend on it, never the other way round. Enum-valued defaults are given by their
//! configuration words (what `plant.toml` says), and each enum's `Default` is the value its word
//! names. Tests (`tests/it/defaults.rs`) check that the validated spec of a file that gives only
//! `rate_hz` equals these constants field by field, and that the library's `Default` impls agree.

use aeroplant_proto::Mode;

/// Plant id (one zenoh key chunk / iceoryx2 service name part).
pub const PLANT_ID: &str = "plant0";

/// Step rate when neither the file nor `--rate` gives one (`simulate`, `fmu`, and `run` without
/// a file). 1 kHz resolves the bundled model's elastic modes (up to ~40 Hz with 13 modes) with
/// 25 steps per period and the 20 rad/s actuators with 300; a file must state its rate.
pub const RATE_HZ: f64 = 1000.0;

/// Highest step rate a file or flag may ask for: above 1 MHz a step (µs) is below what a
/// general-purpose host can pace.
pub const MAX_RATE_HZ: f64 = 1e6;

/// Free-running: the plant is a real-time plant first; lockstep and batch are opt-in.
pub const MODE: Mode = Mode::FreeRunning;

/// Drop missed ticks (sim time lags wall time by what was skipped) rather than bursting to catch
/// up: a burst would feed a controller a compressed time history.
pub const OVERRUN_POLICY: &str = "skip";

/// `wait = "slices-spin"` (see [`crate::runtime::WaitStrategy`] and `docs/pacing.md`): on a VM a
/// whole-period sleep wakes late far more often than a short one.
pub const WAIT: &str = "slices-spin";
/// Slice of `slices` and `slices-spin`, ns.
pub const SLEEP_SLICE_NS: u64 = 100_000;
/// Spin margin of `sleep-spin`, ns.
pub const SLEEP_SPIN_MARGIN_NS: u64 = 200_000;
/// Spin margin of `slices-spin`, ns (at most a quarter of the period is spun, so 10 kHz still
/// leaves three quarters of each period to the other threads).
pub const SLICES_SPIN_MARGIN_NS: u64 = 100_000;

/// Publish every step.
pub const STATE_DECIMATION: u32 = 1;

/// An unstable plant (flutter, fast divergence) is refused unless asked for.
pub const ALLOW_UNSTABLE: bool = false;

/// SCHED_FIFO for the real-time thread (best effort: without the permission, one warning and
/// SCHED_OTHER). Measured with the bundled model at 1 kHz, free-running, 30 s on a 2-vCPU VM
/// with zenoh and the I/O thread running: SCHED_OTHER p99.9 lateness 524 µs, max 3.6 ms, 4
/// deadline misses; SCHED_FIFO 80 p99.9 0.13 µs, max 0.31 ms, no miss (docs/pacing.md). A plant
/// that steps late is a wrong plant for a controller test, so on is the default.
pub const SCHED_FIFO: bool = true;
/// SCHED_FIFO priority: above threaded interrupt handlers (50), so they do not delay a step,
/// and below the kernel's per-CPU migration and watchdog threads (99).
pub const SCHED_PRIORITY: i32 = 80;
/// `mlockall` stays opt-in: with MCL_FUTURE, an unprivileged process whose RLIMIT_MEMLOCK is
/// small gets later allocations refused once the limit is reached (a crash, not a warning), and
/// SCHED_FIFO alone already gave the figures above.
pub const MLOCKALL: bool = false;

/// Actuator order: 3, the ZAERO ASE form a0 / (s³ + a2 s² + a1 s + a0), which gives the model's
/// δ, δ̇ and δ̈ inputs without feedthrough.
pub const ACTUATOR_ORDER: i64 = 3;
/// Actuator bandwidth of the third-order Butterworth form, rad/s (≈ 3.2 Hz: a typical
/// electro-hydraulic surface actuator).
pub const ACTUATOR_BANDWIDTH_RAD_S: f64 = 20.0;
/// Damping ratio of the optional second-order form.
pub const ACTUATOR_ZETA: f64 = 0.7;
/// Position limits, rad (±20°).
pub const ACTUATOR_MIN_RAD: f64 = -0.349_065_850_398_865_9;
/// Position limits, rad (±20°).
pub const ACTUATOR_MAX_RAD: f64 = 0.349_065_850_398_865_9;
/// Rate limit, rad/s (60 °/s).
pub const ACTUATOR_RATE_RAD_S: f64 = 1.047_197_551_196_597_6;
/// Trim deflection of the command coordinates, rad.
pub const ACTUATOR_TRIM_RAD: f64 = 0.0;
/// The engine's throttle range (`[engine]`): a fraction of full thrust, idle to full.
pub const THROTTLE_MIN: f64 = 0.0;
/// See [`THROTTLE_MIN`].
pub const THROTTLE_MAX: f64 = 1.0;

/// Watchdog timeout, ms: 100 control periods of a 1 kHz controller, and above the scheduling
/// jitter of a loaded host, so a live controller never trips it.
pub const WATCHDOG_TIMEOUT_MS: f64 = 100.0;
/// A silent controller gets the surfaces commanded back to trim (the safe state of a plant test).
pub const WATCHDOG_POLICY: &str = "return-to-trim";

/// Divergence bound on ‖x‖₂: far above any physical perturbation state, far below overflow.
pub const MAX_STATE_NORM: f64 = 1e6;

/// Recorder ring between the real-time thread and the writer, rows: 8 s at 1 kHz of writer stall.
pub const RING_ROWS: usize = 8192;

/// zenoh listen endpoint when none is configured (peer / router mode): loopback only, so a plant
/// is not reachable from the network unless its configuration says so.
pub const ZENOH_LISTEN: &str = "tcp/127.0.0.1:7447";

/// `aeroplant run` without a configuration file serves both transports (the file's own default
/// is off: a file lists what it wants).
pub const RUN_WITHOUT_FILE_TRANSPORTS: bool = true;

/// The runtime stores a fresh Status for Info/Status queries this often (free-running and batch;
/// lockstep stores one every step, so a controller sees the counters of its own step).
pub const STATUS_STORE_HZ: f64 = 20.0;
/// zenoh publishes the stored Status this often (`--status-hz`): a dashboard rate.
pub const STATUS_PUBLISH_HZ: f64 = 4.0;
/// Longest wait of a Control request for the runtime's answer (`--control-timeout-ms`).
pub const CONTROL_TIMEOUT_MS: u64 = 2000;
/// Control requests admitted back to back before the rate limit applies.
pub const CONTROL_BURST: f64 = 32.0;
/// Sustained control requests per second admitted (no legitimate controller needs more: a
/// reset, an initial condition, a pause now and then).
pub const CONTROL_RATE_HZ: f64 = 100.0;

/// iceoryx2: subscribers per state service.
pub const IOX2_MAX_SUBSCRIBERS: usize = 16;
/// iceoryx2: controllers (command publishers / clients) per service.
pub const IOX2_MAX_CONTROLLERS: usize = 8;

/// Lockstep / pause: idle sleep between polls when the command source cannot wake the runtime
/// on arrival, ns (the latency such a source costs a step at most).
pub const LOCKSTEP_IDLE_NS: u64 = 20_000;
/// Lockstep: longest blocking wait for a command when the source wakes the runtime on arrival,
/// ns (bounds what a lost wake-up costs; the watchdog and control requests are looked at after
/// each wait).
pub const LOCKSTEP_WAIT_NS: u64 = 1_000_000;
/// Lockstep: re-publish the current state while waiting this often, ns (wall time), so a
/// controller that joined late or lost a sample gets the state it must answer.
pub const LOCKSTEP_REPUBLISH_NS: u64 = 100_000_000;
/// Control requests handled per tick at most (a burst cannot delay a step by more than this
/// many small requests).
pub const MAX_CONTROLS_PER_TICK: u32 = 8;

/// Flight envelope: a running plant rebuilds its model when V has moved this far from the
/// model's condition, m/s. At the bundled case's 50 m/s, 0.5 m/s moves q by 2 %: the elastic
/// roots by well under 1 % between updates, and one update per 0.25 s at a 2 m/s² ramp.
pub const ENVELOPE_GRID_V_M_S: f64 = 0.5;
/// ... or when ρ has moved by this fraction (about 40 m of ISA altitude near sea level).
pub const ENVELOPE_GRID_RHO_REL: f64 = 0.004;
/// Rate of a `set_flight_condition` move without a rate of its own, m/s² (a brisk acceleration
/// of a transport or MALE aircraft; 0.2 g).
pub const ENVELOPE_RATE_V_M_S2: f64 = 2.0;
/// Climb or descent rate of such a move, m/s (2000 ft/min).
pub const ENVELOPE_RATE_ALTITUDE_M_S: f64 = 10.16;
/// Density change rate of a move given by ρ, per second, relative (≈ the 10 m/s climb at sea
/// level).
pub const ENVELOPE_RATE_RHO_REL_S: f64 = 0.001;

// The autopilot bridges (`aeroplant px4`, `aeroplant ardupilot`).

/// PX4's `simulator_mavlink` connects to this TCP port (instance 0).
pub const PX4_PORT: u16 = 4560;
/// PX4's autopilot step in lockstep, µs: 250 Hz, PX4's own rate for its simulated IMU.
pub const PX4_STEP_US: u64 = 4000;
/// A HIL_GPS every this many autopilot steps (10 Hz at 250 Hz): a typical receiver rate.
pub const PX4_GPS_EVERY: u64 = 25;
/// ArduPilot's SITL JSON backend sends its servo packets to this UDP port.
pub const ARDUPILOT_PORT: u16 = 9002;
/// ArduPilot's physics rate (SIM_RATE_HZ in config/sitl/male-uav.ardupilot.parm): 250 Hz, a
/// whole number of steps of the 1 kHz plant and ArduPlane's usual main-loop rate.
pub const ARDUPILOT_FRAME_RATE_HZ: u16 = 250;
/// How long a bridge waits for the autopilot's next message before it stops stepping, s: long
/// enough for an autopilot's start-up (parameter loading, EKF alignment), short enough that a
/// killed autopilot ends the run.
pub const SITL_IDLE_TIMEOUT_S: f64 = 30.0;
/// Validity of the linear model about trim (the bridges warn once beyond): |Δα| ≤ 5°, the
/// range in which lift is linear in α for a clean wing at this Reynolds number.
pub const SITL_VALID_ALPHA_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// |β| ≤ 5°: the side force and yawing moment stay linear in β.
pub const SITL_VALID_BETA_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// |φ| ≤ 30°: the model's gravity terms are linearised in φ (sin φ ≈ φ to 5 %).
pub const SITL_VALID_PHI_RAD: f64 = std::f64::consts::FRAC_PI_6;
/// |ΔV|/V0 ≤ 10 %: the aerodynamics are those of the trim speed (q and k scale with V).
pub const SITL_VALID_DV_REL: f64 = 0.10;

/// Exceedance levels of a campaign signal the spec gives no levels for, as fractions of the
/// run's own peak |value| (`aeroplant campaign`, `docs/campaigns.md`): one level at half the peak
/// counts the run's large excursions, which separates one sharp peak (a discrete gust) from a
/// train of them (a lightly damped mode) without the spec knowing every signal's scale.
pub const CAMPAIGN_EXCEEDANCE_FRACTIONS: &[f64] = &[0.5];

/// Progress lines of a campaign whose stderr is not a terminal (a log file, a batch job): one
/// per tenth of the runs keeps a Slurm log readable for a thousand runs.
pub const CAMPAIGN_PROGRESS_LINES: usize = 10;

/// Runs a campaign job steps in lockstep through one batched plant (`aeroplant campaign
/// --batch`) when it has the machine to itself: `bench_plant --step-only` gives the n = 140 step
/// about half a single step per run from K = 16 on (K = 32 and 64 no better: the product is at
/// the FMA roof, the rest is per run); larger blocks only hold more rows in memory.
pub const CAMPAIGN_BATCH_RUNS: usize = 16;

/// The default `--batch` for `jobs` parallel jobs: [`CAMPAIGN_BATCH_RUNS`] for one job, one run
/// at a time for more. `bench_campaign` on the 2-vCPU AMD EPYC development machine, both in the
/// same run: batching gives 1.14x the throughput of one run at a time with one job, and 0.94x
/// with two (the compute-bound batched step shares the cores worse than the memory-bound single
/// step), so the default is the faster one in each case; the results are the same bytes either way.
pub fn campaign_batch_runs(jobs: usize) -> usize {
    if jobs <= 1 {
        CAMPAIGN_BATCH_RUNS
    } else {
        1
    }
}

/// Bytes of recorded rows one campaign job's lockstep block may hold (every run of a block keeps
/// its rows until it ends): 512 MiB, so two jobs of 32 runs of 10 s, or of 10 runs of 60 s, fit
/// in a few GiB; a block of longer runs gets fewer slots (`docs/campaigns.md`).
pub const CAMPAIGN_BATCH_MEMORY_BYTES: usize = 512 << 20;

/// A recorded row's bytes beyond its values (its two vectors' headers and allocations, the step
/// and time), for [`CAMPAIGN_BATCH_MEMORY_BYTES`].
pub const CAMPAIGN_ROW_OVERHEAD_BYTES: usize = 96;
