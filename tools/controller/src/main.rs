//! `aeroplant-controller`: the example flight controller, flying the pitch doublet against a
//! running plant daemon over zenoh or iceoryx2, in lockstep or free-running.
//!
//! ```sh
//! aeroplant run --config tools/controller/hil_plant.toml --model fd.json --zenoh-listen tcp/127.0.0.1:7447 &
//! aeroplant-controller --plant-id hil-doublet --transport zenoh --connect tcp/127.0.0.1:7447 --record fd_zenoh.csv
//! ```
//!
//! Uses only `aeroplant-proto` (client feature) and the control law of this crate's library.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Result};
use clap::{Parser, ValueEnum};

use aeroplant_controller::client::{fly, FlightOptions};
use aeroplant_controller::{Doublet, Gains};
use aeroplant_proto::client::{Iox2Options, Iox2Transport, ZenohOptions, ZenohTransport};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum TransportKind {
    Zenoh,
    Iceoryx2,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum RunMode {
    /// Take the plant's mode from its Info.
    Auto,
    Lockstep,
    /// The protocol's word (`Mode::FreeRunning`'s name); `free-running` is accepted too.
    #[value(name = "free_running", alias = "free-running")]
    FreeRunning,
}

#[derive(Parser, Debug)]
#[command(
    name = "aeroplant-controller",
    about = "Example flight controller: pitch/roll attitude hold with rate inner loops, flying a pitch doublet"
)]
struct Args {
    /// The plant's id (`plant_id` of its configuration / `aeroplant run --plant-id`).
    #[arg(long, default_value = "hil-doublet")]
    plant_id: String,
    #[arg(long, value_enum, default_value = "zenoh")]
    transport: TransportKind,
    /// zenoh: endpoint of the plant (or a router) to connect to.
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    connect: String,
    /// zenoh: session mode (client | peer).
    #[arg(long, default_value = "client")]
    zenoh_mode: String,
    /// iceoryx2: `global.prefix` (must match the plant's).
    #[arg(long)]
    iox2_prefix: Option<String>,
    /// lockstep: one command per step, waiting for each state; free-running: latest state,
    /// latest-wins commands, paced by the plant.
    #[arg(long, value_enum, default_value = "auto")]
    mode: RunMode,
    /// Gains file (default: the bundled tools/controller/gains.toml).
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Run length, s of simulated time (default: the gains file's scenario).
    #[arg(long)]
    duration: Option<f64>,
    /// Doublet amplitude in degrees (default: the gains file's scenario).
    #[arg(long)]
    amplitude_deg: Option<f64>,
    /// Doublet start, s.
    #[arg(long)]
    start: Option<f64>,
    /// Doublet half-width, s.
    #[arg(long)]
    width: Option<f64>,
    /// Trim deflections of the surfaces (rad, comma-separated in the plant's surface order).
    /// Default: the plant's own (Info.flight's trim deflections, the engine's trim throttle
    /// included), else 0.
    #[arg(long, value_delimiter = ',')]
    trim_rad: Vec<f64>,
    /// Do not reset the plant before the run (lockstep starts from its current state).
    #[arg(long)]
    no_reset: bool,
    /// Record the run (CSV: step, t, theta_ref, every output, every command).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Timeout of each plant interaction, ms.
    #[arg(long, default_value = "5000")]
    timeout_ms: u64,
}

fn run(a: Args) -> Result<()> {
    let gains = match &a.gains {
        Some(p) => Gains::load(p)?,
        None => Gains::bundled(),
    };
    let sc = gains.scenario;
    let doublet = Doublet {
        amplitude_rad: a.amplitude_deg.map_or(sc.doublet.amplitude_rad, f64::to_radians),
        start_s: a.start.unwrap_or(sc.doublet.start_s),
        width_s: a.width.unwrap_or(sc.doublet.width_s),
    };
    let duration = a.duration.unwrap_or(sc.duration_s);
    if !(duration.is_finite() && duration > 0.0) {
        bail!("--duration must be > 0");
    }
    let open_timeout = Duration::from_millis(a.timeout_ms.max(10_000));
    let flight = FlightOptions {
        lockstep: match a.mode {
            RunMode::Auto => None,
            RunMode::Lockstep => Some(true),
            RunMode::FreeRunning => Some(false),
        },
        reset: !a.no_reset,
        trim_rad: a.trim_rad.clone(),
        timeout: Duration::from_millis(a.timeout_ms),
    };
    let t0 = Instant::now();
    let run = match a.transport {
        TransportKind::Zenoh => {
            let opts = ZenohOptions { mode: a.zenoh_mode.clone(), open_timeout, ..ZenohOptions::client(&a.connect) };
            let t = ZenohTransport::open(&a.plant_id, &opts).map_err(|e| anyhow!("zenoh: {e}"))?;
            fly(t, gains, doublet, duration, &flight)?
        }
        TransportKind::Iceoryx2 => {
            let opts = Iox2Options { prefix: a.iox2_prefix.clone(), open_timeout, ..Iox2Options::default() };
            let t = Iox2Transport::open(&a.plant_id, &opts).map_err(|e| anyhow!("iceoryx2: {e}"))?;
            fly(t, gains, doublet, duration, &flight)?
        }
    };
    let wall = t0.elapsed().as_secs_f64();
    let tr = &run.traj;
    let mode = if run.lockstep { "lockstep" } else { "free_running" };
    let max_abs = |name: &str| tr.output(name).map(|v| v.iter().fold(0.0f64, |m, x| m.max(x.abs())));
    println!(
        "{} steps {mode} over {:?} in {wall:.2} s wall: max |theta| {:.4} rad, max |phi| {:.4} rad, {} saturated steps, flags seen {:#x}",
        tr.len(),
        a.transport,
        max_abs("theta").unwrap_or(f64::NAN),
        max_abs("phi").unwrap_or(f64::NAN),
        run.saturated_steps,
        run.flags_seen
    );
    if let Some(p) = &a.record {
        tr.write_csv(p)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("aeroplant-controller: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
