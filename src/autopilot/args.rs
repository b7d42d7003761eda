//! `aeroplant px4` and `aeroplant ardupilot`: command-line arguments → the bridge's settings
//! (the plant id and zenoh endpoint default to those of the configuration `aeroplant run` would
//! use), the plant connection, one autopilot served until it goes, SIGINT / SIGTERM or the
//! duration; a ready line on start and a summary line at the end (stdout).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use aeroplant_proto::client::{Iox2Options, Iox2Transport, Transport, ZenohOptions, ZenohTransport};
use aeroplant_sitl::kinematics::Home;
use aeroplant_sitl::sensors::SensorConfig;
use anyhow::{anyhow, bail, Result};
use clap::{Args, ValueEnum};

use super::ardupilot::{self, ArduPilotSettings};
use super::px4::{self, Px4Settings};
use super::{SurfaceMap, Vehicle};
use crate::config::Overrides;
use crate::defaults;

/// The transport to the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlantTransport {
    Zenoh,
    Iceoryx2,
}

/// How to reach the plant, and what both bridges share.
#[derive(Debug, Clone, Args)]
pub struct BridgeArgs {
    /// Plant configuration whose plant id and zenoh listen endpoint to use (as `aeroplant run`:
    /// config/plant.toml of the source tree, else the built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Plant id (else the configuration's).
    #[arg(long)]
    pub plant_id: Option<String>,
    /// Transport to the plant: zenoh (any host) or iceoryx2 (this host).
    #[arg(long, value_enum, default_value_t = PlantTransport::Zenoh)]
    pub transport: PlantTransport,
    /// zenoh endpoint of the plant (else the configuration's first listen endpoint).
    #[arg(long)]
    pub zenoh_connect: Option<String>,
    /// iceoryx2 prefix of the plant (its `--iox2-prefix`).
    #[arg(long)]
    pub iox2_prefix: Option<String>,
    /// Surface map: autopilot outputs → surface deflections about trim (TOML; the bundled
    /// aircraft's tables are config/sitl/male-uav-px4.toml and male-uav-ardupilot.toml).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Address the autopilot connects to; loopback unless you choose otherwise.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Stop after this much simulated time, s (else until the autopilot goes or SIGINT).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Keep the plant's state at start (else the plant is reset to trim first).
    #[arg(long)]
    pub keep_state: bool,
    /// Stop stepping when nothing came from the autopilot for this long, s.
    #[arg(long, default_value_t = defaults::SITL_IDLE_TIMEOUT_S)]
    pub idle_timeout_s: f64,
    /// Home (the NED origin): LAT_DEG,LON_DEG,ALT_M (else PX4's SITL home, Zürich, 488 m).
    #[arg(long)]
    pub home: Option<String>,
}

/// Arguments of `aeroplant px4`.
#[derive(Debug, Clone, Args)]
pub struct Px4Args {
    #[command(flatten)]
    pub bridge: BridgeArgs,
    /// TCP port PX4 connects to (PX4 instance N uses 4560 + N).
    #[arg(long, default_value_t = defaults::PX4_PORT)]
    pub port: u16,
    /// Autopilot step (lockstep), µs: a whole number of plant steps.
    #[arg(long, default_value_t = defaults::PX4_STEP_US)]
    pub step_us: u64,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Arguments of `aeroplant ardupilot`.
#[derive(Debug, Clone, Args)]
pub struct ArduPilotArgs {
    #[command(flatten)]
    pub bridge: BridgeArgs,
    /// UDP port ArduPilot sends its servo packets to.
    #[arg(long, default_value_t = defaults::ARDUPILOT_PORT)]
    pub port: u16,
    /// ArduPilot's physics rate (its SIM_RATE_HZ; every servo packet's frame_rate must be this),
    /// Hz: a whole number of plant steps per frame.
    #[arg(long, default_value_t = defaults::ARDUPILOT_FRAME_RATE_HZ)]
    pub frame_rate: u16,
}

fn home(s: Option<&str>) -> Result<Home> {
    let Some(s) = s else { return Ok(Home::PX4_DEFAULT) };
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow!("--home: '{s}' is not LAT_DEG,LON_DEG,ALT_M"))?;
    match v[..] {
        [lat, lon, alt] if lat.abs() <= 90.0 && lon.abs() <= 180.0 && alt.is_finite() => {
            Ok(Home { lat_deg: lat, lon_deg: lon, alt_m: alt })
        }
        _ => bail!("--home: '{s}' is not LAT_DEG,LON_DEG,ALT_M (|lat| ≤ 90, |lon| ≤ 180)"),
    }
}

fn default_map(file: &str) -> PathBuf {
    crate::daemon::source_dir().join("config/sitl").join(file)
}

fn signal_watcher(stop: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    let set = crate::daemon::block_signals();
    std::thread::spawn(move || {
        while !stop.load(Ordering::Relaxed) {
            if crate::daemon::wait_signal(&set, Duration::from_millis(100)).is_some() {
                stop.store(true, Ordering::Relaxed);
            }
        }
    })
}

/// CPU time of this process, s.
fn cpu_s() -> f64 {
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `u` is a valid rusage to write into.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return f64::NAN;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

impl BridgeArgs {
    fn check(&self) -> Result<()> {
        if !(self.idle_timeout_s.is_finite() && self.idle_timeout_s > 0.0) {
            bail!("--idle-timeout-s: must be > 0, got {}", self.idle_timeout_s);
        }
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0) {
                bail!("--duration-s: must be > 0, got {d}");
            }
        }
        home(self.home.as_deref())?;
        Ok(())
    }

    /// Connects to the plant and calls `serve` with the vehicle (for an autopilot step of
    /// `step_s`) and the surface map (`map` or the bundled `default_map_file`).
    fn with_vehicle(
        &self,
        step_s: f64,
        default_map_file: &str,
        serve: &mut dyn FnMut(&mut dyn VehicleRun, &mut SurfaceMap) -> Result<()>,
    ) -> Result<()> {
        self.check()?;
        let o = Overrides { plant_id: self.plant_id.clone(), ..Overrides::default() };
        let (cfg, file) = crate::daemon::load_run_config(self.config.as_deref(), &o)?;
        let timeout = Duration::from_secs(10);
        let home = home(self.home.as_deref())?;
        let map_path = self.map.clone().unwrap_or_else(|| default_map(default_map_file));
        match self.transport {
            PlantTransport::Zenoh => {
                let endpoint =
                    crate::bridge::args::plant_endpoint(&cfg, file.as_deref(), self.zenoh_connect.as_deref())?;
                let t = ZenohTransport::open(&cfg.plant_id, &ZenohOptions::client(&endpoint))
                    .map_err(|e| anyhow!("zenoh ({endpoint}): {e}"))?;
                self.serve_on(t, timeout, step_s, home, &map_path, serve)
            }
            PlantTransport::Iceoryx2 => {
                let o = Iox2Options { prefix: self.iox2_prefix.clone(), ..Iox2Options::default() };
                let t = Iox2Transport::open(&cfg.plant_id, &o).map_err(|e| anyhow!("iceoryx2: {e}"))?;
                self.serve_on(t, timeout, step_s, home, &map_path, serve)
            }
        }
    }

    fn serve_on<T: Transport + 'static>(
        &self,
        t: T,
        timeout: Duration,
        step_s: f64,
        home: Home,
        map_path: &Path,
        serve: &mut dyn FnMut(&mut dyn VehicleRun, &mut SurfaceMap) -> Result<()>,
    ) -> Result<()> {
        let mut v = Vehicle::connect(t, timeout, step_s, home, self.keep_state)?;
        let mut map = SurfaceMap::load(map_path, v.info(), &v.trim)?;
        serve(&mut v, &mut map)
    }
}

/// The bridges' loops over a vehicle of any transport.
trait VehicleRun {
    fn px4(&mut self, map: &mut SurfaceMap, s: &Px4Settings, stop: &AtomicBool) -> Result<px4::Px4Report>;
    fn ardupilot(
        &mut self,
        map: &mut SurfaceMap,
        s: &ArduPilotSettings,
        stop: &AtomicBool,
    ) -> Result<ardupilot::ArduPilotReport>;
    fn describe(&self) -> String;
}

impl<T: Transport> VehicleRun for Vehicle<T> {
    fn px4(&mut self, map: &mut SurfaceMap, s: &Px4Settings, stop: &AtomicBool) -> Result<px4::Px4Report> {
        let d = self.describe();
        px4::run(self, map, s, stop, |a| ready_line("px4", a, &d))
    }

    fn ardupilot(
        &mut self,
        map: &mut SurfaceMap,
        s: &ArduPilotSettings,
        stop: &AtomicBool,
    ) -> Result<ardupilot::ArduPilotReport> {
        let d = self.describe();
        ardupilot::run(self, map, s, stop, |a| ready_line("ardupilot", a, &d))
    }

    fn describe(&self) -> String {
        format!(
            "plant '{}' at {} Hz, {} plant steps per autopilot step, trim V = {} m/s, IMU from {}",
            self.info().plant_id,
            1e9 / self.info().dt_ns as f64,
            self.plant_steps(),
            self.trim.v_m_s,
            if self.has_imu() { "the plant's imu sensor" } else { "the rigid body (no imu sensor)" }
        )
    }
}

fn ready_line(which: &str, addr: std::net::SocketAddr, describe: &str) {
    use std::io::Write;
    println!("aeroplant {which}: ready on {addr}; {describe}");
    let _ = std::io::stdout().flush();
}

/// `aeroplant px4`.
pub fn run_px4(a: &Px4Args) -> Result<()> {
    if a.step_us == 0 {
        bail!("--step-us: must be ≥ 1");
    }
    let s = Px4Settings {
        host: a.bridge.host.clone(),
        port: a.port,
        step_us: a.step_us,
        gps_every: defaults::PX4_GPS_EVERY,
        idle_timeout: Duration::from_secs_f64(a.bridge.idle_timeout_s),
        duration_s: a.bridge.duration_s,
        sensors: SensorConfig { seed: a.seed, ..SensorConfig::default() },
    };
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = signal_watcher(stop.clone());
    let mut result = None;
    let r = a.bridge.with_vehicle(a.step_us as f64 * 1e-6, "male-uav-px4.toml", &mut |v, map| {
        result = Some(v.px4(map, &s, &stop)?);
        Ok(())
    });
    stop.store(true, Ordering::Relaxed);
    let _ = watcher.join();
    r?;
    let rep = result.ok_or_else(|| anyhow!("px4: no run"))?;
    let d = rep.decoder;
    println!(
        "aeroplant px4: {}; {} steps ({:.3} s simulated) in {:.3} s wall ({:.0} steps/s, CPU {:.3} s); received {} messages, {} heartbeats; dropped: {} bad checksums, {} unknown messages, {} MAVLink 1 frames, {} garbage bytes, {} duplicate actuator messages, {} non-finite controls; sent {} GPS, {} ground truth",
        rep.end,
        rep.steps,
        rep.sim_s,
        rep.wall_s,
        rep.steps as f64 / rep.wall_s.max(1e-9),
        cpu_s(),
        d.messages,
        rep.heartbeats,
        d.bad_crc,
        d.unknown,
        d.v1_frames,
        d.garbage_bytes,
        rep.duplicates,
        rep.rejected_controls,
        rep.gps_sent,
        rep.ground_truth_sent
    );
    Ok(())
}

/// `aeroplant ardupilot`.
pub fn run_ardupilot(a: &ArduPilotArgs) -> Result<()> {
    if a.frame_rate == 0 {
        bail!("--frame-rate: must be ≥ 1");
    }
    let s = ArduPilotSettings {
        host: a.bridge.host.clone(),
        port: a.port,
        idle_timeout: Duration::from_secs_f64(a.bridge.idle_timeout_s),
        frame_rate_hz: a.frame_rate,
        duration_s: a.bridge.duration_s,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = signal_watcher(stop.clone());
    let mut result = None;
    let r = a.bridge.with_vehicle(1.0 / f64::from(a.frame_rate), "male-uav-ardupilot.toml", &mut |v, map| {
        result = Some(v.ardupilot(map, &s, &stop)?);
        Ok(())
    });
    stop.store(true, Ordering::Relaxed);
    let _ = watcher.join();
    r?;
    let rep = result.ok_or_else(|| anyhow!("ardupilot: no run"))?;
    println!(
        "aeroplant ardupilot: {}; {} steps ({:.3} s simulated) in {:.3} s wall ({:.0} steps/s, CPU {:.3} s); {} packets; dropped: {} of the wrong size or magic, {} of another frame rate, {} with refused PWM; {} repeats, {} skipped frames, {} restarts",
        rep.end,
        rep.steps,
        rep.sim_s,
        rep.wall_s,
        rep.steps as f64 / rep.wall_s.max(1e-9),
        cpu_s(),
        rep.packets,
        rep.rejected_packets,
        rep.rejected_rate,
        rep.rejected_pwm,
        rep.repeats,
        rep.skipped_frames,
        rep.restarts
    );
    Ok(())
}
