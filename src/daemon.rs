//! The plant daemon (`aeroplant run`): configuration → model → plant → runtime on its own
//! thread, transports on theirs, signals → clean shutdown.
//!
//! Owns the process-level wiring and nothing of the numerics or the protocol:
//!
//! 1. Configuration: `--config FILE`, else `config/plant.toml` of the source tree, else
//!    built-in defaults (1 kHz, free-running, both transports on). CLI flags override the file.
//! 2. Model: `--model`, else the config's `model`. If that file does not exist and is the
//!    default one (`build/model.json` of `config/plant.toml`), or no model is configured, the
//!    bundled `config/cases/male-uav` case is assembled (aeroelastic, 6 elastic modes) on first
//!    start and **cached under `target/aeroplant/`** (file name carries a hash of the case files,
//!    so an edited case is re-assembled).
//! 3. [`DiscretePlant`](crate::plant::DiscretePlant) and [`Runtime`] from the config; the
//!    runtime runs on the `aeroplant-rt` thread, which also creates the iceoryx2 real-time ports.
//! 4. Transports ([`crate::transport`]): zenoh (session, I/O thread, control worker) and
//!    iceoryx2 (real-time ports + request-response service thread).
//! 5. Shutdown ([`Daemon::stop`]): stop flag → the runtime returns → recording flushed →
//!    iceoryx2 ports and services dropped (no shared memory left once clients are gone) → zenoh
//!    undeclared and closed within a bounded time.
//!
//! [`run_cli`] adds signal handling: SIGINT / SIGTERM are blocked in every thread (before any is
//! spawned) and taken synchronously by the main thread with `sigtimedwait`; iceoryx2 nodes are
//! created with `SignalHandlingMode::Disabled`.

use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{anyhow, bail, Context, Result};
use clap::Args;

use crate::artifact::ModelArtifact;
use crate::config::{load_config_with, Overrides, PlantSpec};
use crate::runtime::record::{RecordLayout, RecordSummary, RecorderHandle};
use crate::runtime::{start_recorder, Io, Mode, MonotonicClock, RunEnd, RunReport, Runtime};
use crate::spec::ModelOptions;
use crate::transport::iox2::{Iox2Services, Iox2Settings};
use crate::transport::zenoh::ZenohHandle;
use crate::transport::{control, iox2, zenoh, Fanout, Wire};

/// `aeroplant run` options. Every flag overrides the configuration file.
#[derive(Debug, Clone, Default, Args)]
pub struct RunArgs {
    /// Plant configuration (TOML). Default: config/plant.toml of the source tree if present,
    /// else built-in defaults (1 kHz free-running, zenoh and iceoryx2 on).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Model artifact (`aeroplant assemble ... -o model.json`). Default: the config's `model`,
    /// else the bundled male-uav model (assembled once and cached under target/aeroplant/).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// free_running | lockstep | batch
    #[arg(long)]
    pub mode: Option<String>,
    /// Step rate, Hz.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Plant id (1-64 of A-Z a-z 0-9 _ -): keys `aeroplant/<id>/...`, iceoryx2 services likewise.
    #[arg(long)]
    pub plant_id: Option<String>,
    /// zenoh listen endpoint (repeatable); implies --zenoh. Default tcp/127.0.0.1:7447.
    #[arg(long)]
    pub zenoh_listen: Vec<String>,
    /// zenoh connect endpoint (repeatable); implies --zenoh.
    #[arg(long)]
    pub zenoh_connect: Vec<String>,
    /// zenoh session mode: peer | client | router; implies --zenoh.
    #[arg(long)]
    pub zenoh_mode: Option<String>,
    /// zenoh JSON5 config file (scouting etc. as in the file); implies --zenoh.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Enable zenoh even if the config disables it.
    #[arg(long)]
    pub zenoh: bool,
    /// Disable zenoh.
    #[arg(long, conflicts_with = "zenoh")]
    pub no_zenoh: bool,
    /// Enable iceoryx2 even if the config disables it.
    #[arg(long)]
    pub iceoryx2: bool,
    /// Disable iceoryx2.
    #[arg(long, conflicts_with = "iceoryx2")]
    pub no_iceoryx2: bool,
    /// iceoryx2 file prefix (`global.prefix`, default iox2_); implies --iceoryx2. Controllers
    /// must use the same.
    #[arg(long)]
    pub iox2_prefix: Option<String>,
    /// Stop after this many steps (lockstep, batch) or ticks (free-running).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Publish every N-th state (free-running, batch).
    #[arg(long)]
    pub decimation: Option<u32>,
    /// Record to this CSV file.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Record to this MCAP file.
    #[arg(long)]
    pub mcap: Option<PathBuf>,
    /// Status publications per second (zenoh).
    #[arg(long, default_value_t = crate::defaults::STATUS_PUBLISH_HZ)]
    pub status_hz: f64,
    /// Longest wait for the runtime to answer a Control request, ms.
    #[arg(long, default_value_t = crate::defaults::CONTROL_TIMEOUT_MS)]
    pub control_timeout_ms: u64,
    /// Build the plant even if it is unstable.
    #[arg(long)]
    pub allow_unstable: bool,
}

/// Where the source tree is (config/, target/).
pub(crate) fn source_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The bundled case directory.
pub fn bundled_case_dir() -> PathBuf {
    source_dir().join("config/cases/male-uav")
}

/// The model path of config/plant.toml (`../build/model.json` from config/).
pub fn default_model_path() -> PathBuf {
    source_dir().join("build/model.json")
}

/// Lexical normalisation (`a/b/../c` → `a/c`), no file-system access.
fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            Component::CurDir => {}
            c => out.push(c.as_os_str()),
        }
    }
    out
}

fn hash_dir(dir: &Path) -> Result<String> {
    use sha2::{Digest, Sha256};
    fn walk(d: &Path, files: &mut Vec<PathBuf>) -> std::io::Result<()> {
        for e in std::fs::read_dir(d)? {
            let p = e?.path();
            if p.is_dir() {
                walk(&p, files)?;
            } else {
                files.push(p);
            }
        }
        Ok(())
    }
    let mut files = Vec::new();
    walk(dir, &mut files).with_context(|| format!("{}: cannot read the bundled case", dir.display()))?;
    files.sort();
    let mut h = Sha256::new();
    for f in &files {
        h.update(f.strip_prefix(dir).unwrap_or(f).to_string_lossy().as_bytes());
        h.update(std::fs::read(f).with_context(|| format!("{}: cannot read", f.display()))?);
    }
    Ok(h.finalize().iter().take(8).map(|b| format!("{b:02x}")).collect())
}

/// The bundled male-uav model (aeroelastic, 6 elastic modes), assembled on first use and cached
/// in `target/aeroplant/male-uav-aeroelastic-e6-<case hash>.json`. Returns the artifact and the
/// cache path.
pub fn bundled_model() -> Result<(ModelArtifact, PathBuf)> {
    let case = bundled_case_dir();
    let hash = hash_dir(&case)?;
    // The spec is part of the cache key: a changed default fit gives a new file, never a stale one.
    let spec = ModelOptions { scenario: Some("aeroelastic".into()), elastic: Some("6".into()), ..Default::default() }
        .validate()?;
    let spec_hash: String = {
        use sha2::{Digest, Sha256};
        let d = Sha256::digest(format!("{spec:?} {}", env!("CARGO_PKG_VERSION")).as_bytes());
        d.iter().take(4).map(|b| format!("{b:02x}")).collect()
    };
    let cache = source_dir().join("target/aeroplant").join(format!("male-uav-aeroelastic-e6-{hash}-{spec_hash}.json"));
    if let Ok(a) = ModelArtifact::read(&cache) {
        return Ok((a, cache));
    }
    let built = (|| -> Result<_> {
        let l = crate::spec::load(&case)?;
        let b = crate::spec::build(&l, &spec)?;
        Ok((crate::spec::artifact(&case, &l, &b), b.notes()))
    })();
    let (a, notes) = built.context("assembling the bundled male-uav model")?;
    if let Some(dir) = cache.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    // Write to a unique temporary name and rename: parallel first starts never see half a file.
    let tmp = cache.with_extension(format!("tmp{}", std::process::id()));
    a.write(&tmp)?;
    std::fs::rename(&tmp, &cache).with_context(|| format!("{}: cannot write", cache.display()))?;
    for n in notes {
        eprintln!("{n}");
    }
    eprintln!(
        "aeroplant: assembled the bundled male-uav model (aeroelastic, 6 elastic modes), cached at {}",
        cache.display()
    );
    Ok((a, cache))
}

/// The moving flight condition of a plant whose artifact has a model family (with the config's
/// `[schedule]`); None for an older artifact, which then runs at its one condition.
pub fn envelope_for(
    cfg: &PlantSpec,
    artifact: &ModelArtifact,
    plant: &crate::plant::DiscretePlant,
    model_path: &Path,
) -> Result<Option<crate::runtime::envelope::EnvelopeRt>> {
    let Some(family) = &artifact.family else {
        if cfg.schedule.is_some() {
            bail!(
                "{}: [schedule]: the model artifact {} has no model family (assemble it again with this version)",
                cfg.source,
                model_path.display()
            );
        }
        return Ok(None);
    };
    crate::runtime::envelope::for_family(
        Some(family),
        &artifact.model,
        plant,
        cfg.schedule.as_ref(),
        cfg.mode == Mode::FreeRunning,
    )
    .map_err(|e| anyhow!("{}: model {}: {e}", cfg.source, model_path.display()))
}

/// The Info's fit summary from the artifact's provenance (None when the model had no fit).
pub fn fit_summary(a: &ModelArtifact) -> Option<aeroplant_proto::FitSummary> {
    let p = &a.provenance;
    let method = p.fit_method.clone()?;
    Some(aeroplant_proto::FitSummary {
        method,
        n_lag_states: p.n_lag_states as u64,
        lag_roots: p.lag_roots.clone(),
        k_fit_max: p.fit_choices.as_ref().map(|c| c.k_fit_max),
        gate_root_error: p.gate.as_ref().map(|g| g.root_error_max),
        gate_crossing_error: p.gate.as_ref().and_then(|g| g.crossing_error),
        gate_response_error: p.gate.as_ref().map(|g| g.response_error_max),
        gate_passed: p.gate.as_ref().map(|g| g.passed),
    })
}

/// The configuration the daemon runs with (file + CLI overrides) and where it came from.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub config: PlantSpec,
    /// None: built-in defaults.
    pub config_file: Option<PathBuf>,
    pub zenoh: bool,
    pub iox2: bool,
    pub iox2_settings: Iox2Settings,
}

impl RunArgs {
    /// The flags that override the configuration file (validated with it, in [`crate::config`]).
    pub fn overrides(&self) -> Overrides {
        let zenoh_implied = !self.zenoh_listen.is_empty()
            || !self.zenoh_connect.is_empty()
            || self.zenoh_mode.is_some()
            || self.zenoh_config.is_some();
        Overrides {
            plant_id: self.plant_id.clone(),
            rate_hz: self.rate,
            mode: self.mode.clone(),
            state_decimation: self.decimation,
            allow_unstable: self.allow_unstable,
            csv: self.csv.clone(),
            mcap: self.mcap.clone(),
            zenoh_enabled: if self.no_zenoh { Some(false) } else { (self.zenoh || zenoh_implied).then_some(true) },
            zenoh_mode: self.zenoh_mode.clone(),
            zenoh_listen: self.zenoh_listen.clone(),
            zenoh_connect: self.zenoh_connect.clone(),
            zenoh_config_file: self.zenoh_config.clone(),
            iceoryx2_enabled: if self.no_iceoryx2 {
                Some(false)
            } else {
                (self.iceoryx2 || self.iox2_prefix.is_some()).then_some(true)
            },
        }
    }
}

/// The plant configuration `aeroplant run` uses, with `o` applied and validated: `config`, else
/// `config/plant.toml` of the source tree if present, else the built-in defaults; and the file
/// it came from. `aeroplant foxglove` finds the plant it follows the same way.
pub fn load_run_config(config: Option<&Path>, o: &Overrides) -> Result<(PlantSpec, Option<PathBuf>)> {
    let default_file = source_dir().join("config/plant.toml");
    Ok(match config {
        Some(p) => (load_config_with(p, o).map_err(|e| anyhow!("{e}"))?, Some(p.to_path_buf())),
        None if default_file.is_file() => {
            (load_config_with(&default_file, o).map_err(|e| anyhow!("{e}"))?, Some(default_file))
        }
        None => (crate::config::builtin_with(o).map_err(|e| anyhow!("{e}"))?, None),
    })
}

/// `--zenoh-config`, when given, must name a file (`aeroplant run` and `aeroplant foxglove`).
pub fn check_zenoh_config(file: Option<&Path>) -> Result<()> {
    match file {
        Some(f) if !f.is_file() => bail!("--zenoh-config: {}: no such file", f.display()),
        _ => Ok(()),
    }
}

/// Loads the configuration with the CLI overrides applied and validated once (no side effects).
pub fn resolve(args: &RunArgs) -> Result<Resolved> {
    check_zenoh_config(args.zenoh_config.as_deref())?;
    let (cfg, file) = load_run_config(args.config.as_deref(), &args.overrides())?;
    if let Some(p) = &args.iox2_prefix {
        aeroplant_proto::client::iox2_config(Some(p)).map_err(|e| anyhow!("--iox2-prefix \"{p}\": {e}"))?;
    }
    if !(args.status_hz.is_finite() && args.status_hz > 0.0) {
        bail!("--status-hz: must be > 0, got {}", args.status_hz);
    }
    Ok(Resolved {
        zenoh: cfg.transports.zenoh.enabled,
        iox2: cfg.transports.iceoryx2_enabled,
        config: cfg,
        config_file: file,
        iox2_settings: Iox2Settings { prefix: args.iox2_prefix.clone(), ..Iox2Settings::default() },
    })
}

/// Loads the model the configuration asks for (see the module docs for the bundled fallback).
///
/// Returns the artifact, its path, and whether it is the bundled model.
pub fn load_model(args: &RunArgs, cfg: &PlantSpec) -> Result<(ModelArtifact, PathBuf)> {
    let path = args.model.clone().or_else(|| cfg.model.clone());
    match path {
        Some(p) if p.exists() => Ok((ModelArtifact::read(&p)?, p)),
        Some(p) if args.model.is_none() && normalize(&p) == normalize(&default_model_path()) => bundled_model(),
        Some(p) if args.model.is_some() => {
            bail!("--model {}: file does not exist (make one with `aeroplant assemble ... -o FILE`)", p.display())
        }
        Some(p) => bail!(
            "{}: model: file {} does not exist (make one with `aeroplant assemble ... -o FILE`)",
            cfg.source,
            p.display()
        ),
        None => bundled_model(),
    }
}

/// What a started daemon runs (for logs and tests).
#[derive(Debug, Clone)]
pub struct DaemonInfo {
    pub plant_id: String,
    pub mode: Mode,
    pub rate_hz: f64,
    pub model: PathBuf,
    pub model_hash: String,
    /// zenoh listen endpoints (None: zenoh off).
    pub zenoh: Option<Vec<String>>,
    /// iceoryx2 prefix (None: iceoryx2 off; Some("") = default prefix).
    pub iox2: Option<String>,
    /// The stderr warning line when the model runs with unstable open-loop roots.
    pub unstable_warning: Option<String>,
}

impl DaemonInfo {
    /// The one-line start-up message (`aeroplant: ready ...`).
    pub fn ready_line(&self) -> String {
        format!(
            "aeroplant: ready plant_id={} mode={} rate_hz={} model_hash={} zenoh={} iceoryx2={} model={}",
            self.plant_id,
            self.mode.as_str(),
            self.rate_hz,
            self.model_hash,
            self.zenoh.as_ref().map_or("off".to_string(), |l| if l.is_empty() { "on".into() } else { l.join(",") }),
            self.iox2.as_ref().map_or("off".to_string(), |p| if p.is_empty() { "iox2_".into() } else { p.clone() }),
            self.model.display()
        )
    }
}

/// How a daemon run ended.
#[derive(Debug)]
pub struct DaemonReport {
    pub run: RunReport,
    pub recording: Option<RecordSummary>,
    /// False if zenoh's close did not finish within its deadline.
    pub zenoh_closed: bool,
}

/// A running daemon (in this process). Drop stops it too, without the report.
pub struct Daemon {
    stop: Arc<AtomicBool>,
    rt: Option<JoinHandle<Option<RunReport>>>,
    zenoh: Option<ZenohHandle>,
    iox2: Option<Iox2Services>,
    recorder: Option<RecorderHandle>,
    pub wire: Arc<Wire>,
    pub info: DaemonInfo,
}

impl Daemon {
    /// Resolves the configuration, loads the model, builds the plant and runtime, starts the
    /// transports and the runtime thread. Returns once everything is up.
    ///
    /// A model with slow unstable roots (the bundled male-uav one has a spiral mode doubling in
    /// about 22 s) runs, with a warning naming them; flutter and fast divergence are refused by
    /// the plant unless `allow_unstable` (see `crate::plant::stability`).
    pub fn start(args: &RunArgs) -> Result<Self> {
        iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
        let r = resolve(args)?;
        let (artifact, model_path) = load_model(args, &r.config)?;
        let d = Self::start_with(args, r, artifact, model_path)?;
        // After a successful start only: an error stays the one line on stderr.
        if let Some(w) = &d.info.unstable_warning {
            eprintln!("{w}");
        }
        Ok(d)
    }

    /// As [`start`](Self::start) with an already resolved configuration and model.
    pub fn start_with(args: &RunArgs, r: Resolved, artifact: ModelArtifact, model_path: PathBuf) -> Result<Self> {
        iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
        let cfg = &r.config;
        let plant = cfg
            .build_plant(&artifact.model)
            .map_err(|e| anyhow!("{}", e.naming(&format!("{}: model {}", cfg.source, model_path.display()))))?;
        let unstable_warning = crate::plant::stability::warning_line(plant.unstable_modes());
        let keys = aeroplant_proto::keys::PlantKeys::new(&cfg.plant_id)?;
        let mut wire = Wire::new(keys, &plant, cfg.mode, &artifact.model_hash())?;
        wire.set_fit(fit_summary(&artifact))?;
        let envelope = envelope_for(cfg, &artifact, &plant, &model_path)?;
        wire.set_flight(envelope.as_ref().map(|e| crate::runtime::envelope::flight_status(&e.status())))?;
        let wire = Arc::new(wire);

        let mut settings = cfg.runtime_settings();
        // Lockstep: every step, so a controller sees its own step's counters right after it;
        // otherwise the runtime's default cadence (defaults::STATUS_STORE_HZ).
        settings.status_every = if cfg.mode == Mode::Lockstep { 1 } else { 0 };

        let mut recorder = None;
        let mut producer = None;
        if cfg.recording.csv.is_some() || cfg.recording.mcap.is_some() {
            let (p, h) = start_recorder(
                &cfg.recording,
                &RecordLayout::from_plant(&plant, &cfg.plant_id).with_info(wire.info.clone()),
            )?;
            producer = Some(p);
            recorder = Some(h);
        }

        let gust = cfg.gust_input(&plant).map_err(|e| anyhow!("{e}"))?;
        let mut runtime = Runtime::new(plant, settings, MonotonicClock).map_err(|e| anyhow!("{e}"))?;
        if let Some(g) = gust {
            runtime.set_gust_input(g);
        }
        if let Some(e) = envelope {
            runtime.set_envelope_rt(e);
        }
        if let Some(p) = producer {
            runtime.attach_recorder(p);
        }
        wire.store_status(&runtime.status());

        let (broker, mut port) = control::channel(wire.clone(), Duration::from_millis(args.control_timeout_ms.max(1)));

        let mut zenoh_parts = None;
        let mut zenoh_handle = None;
        if r.zenoh {
            let period = Duration::from_secs_f64(1.0 / args.status_hz.max(0.01));
            let (c, s, h) = zenoh::start(&cfg.transports.zenoh, wire.clone(), broker.clone(), period)
                .map_err(|e| anyhow!("starting zenoh: {e}"))?;
            zenoh_parts = Some((c, s));
            zenoh_handle = Some(h);
        }
        let iox2_services = if r.iox2 {
            Some(
                Iox2Services::start(&r.iox2_settings, wire.clone(), broker.clone())
                    .map_err(|e| anyhow!("starting iceoryx2: {e}"))?,
            )
        } else {
            None
        };

        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let (st, w, iox_settings, use_iox2, max_steps) =
            (stop.clone(), wire.clone(), r.iox2_settings.clone(), r.iox2, args.steps);
        let rt = std::thread::Builder::new()
            .name("aeroplant-rt".into())
            .spawn(move || {
                let mut fan = Fanout::new();
                // Commands and control requests wake this thread's lockstep wait.
                w.doorbell.register_current_thread();
                fan.doorbell = Some(w.doorbell.clone());
                if let Some((c, s)) = zenoh_parts {
                    fan.sources.push(Box::new(c));
                    fan.sinks.push(Box::new(s));
                }
                if use_iox2 {
                    match iox2::create_rt(&iox_settings, w) {
                        Ok((c, s)) => {
                            fan.sources.push(Box::new(c));
                            fan.sinks.push(Box::new(s));
                        }
                        Err(e) => {
                            let _ = ready_tx.send(Err(format!("starting iceoryx2: {e}")));
                            return None;
                        }
                    }
                }
                let _ = ready_tx.send(Ok(()));
                let report = {
                    let (mut commands, mut states) = fan.split();
                    let mut io = Io { commands: &mut commands, states: &mut states, control: &mut port };
                    runtime.run(&mut io, &st, max_steps)
                };
                drop(runtime.take_recorder());
                drop(fan); // iceoryx2 ports are dropped on the thread that made them
                Some(report)
            })
            .context("spawning the runtime thread")?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = rt.join();
                bail!("{e}");
            }
            Err(_) => bail!("the runtime thread ended during start-up"),
        }

        let info = DaemonInfo {
            plant_id: cfg.plant_id.clone(),
            mode: cfg.mode,
            rate_hz: cfg.rate_hz,
            model: model_path,
            model_hash: artifact.model_hash(),
            zenoh: zenoh_handle.as_ref().map(|h| h.listen.clone()),
            iox2: r.iox2.then(|| r.iox2_settings.prefix.clone().unwrap_or_default()),
            unstable_warning,
        };
        Ok(Self { stop, rt: Some(rt), zenoh: zenoh_handle, iox2: iox2_services, recorder, wire, info })
    }

    /// True once the runtime returned (step limit, Stop, fault).
    pub fn is_finished(&self) -> bool {
        self.rt.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Asks the runtime to stop (returns at once).
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::Release);
    }

    /// Stops and tears everything down (see the module docs); returns the run report.
    pub fn stop(mut self) -> Result<DaemonReport> {
        self.request_stop();
        self.finish()
    }

    /// Waits for the runtime to end on its own (`--steps`), then tears down.
    pub fn wait(mut self) -> Result<DaemonReport> {
        self.finish()
    }

    fn finish(&mut self) -> Result<DaemonReport> {
        let run = self
            .rt
            .take()
            .ok_or_else(|| anyhow!("daemon already stopped"))?
            .join()
            .map_err(|_| anyhow!("the runtime thread panicked"))?
            .ok_or_else(|| anyhow!("the runtime thread gave no report"))?;
        let recording = match self.recorder.take() {
            Some(r) => Some(r.finish()?),
            None => None,
        };
        if let Some(s) = self.iox2.take() {
            s.shutdown();
        }
        let zenoh_closed = self.zenoh.take().is_none_or(|z| z.shutdown(Duration::from_secs(3)));
        Ok(DaemonReport { run, recording, zenoh_closed })
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if self.rt.is_some() {
            self.request_stop();
            let _ = self.finish();
        }
    }
}

/// Blocks SIGINT and SIGTERM in the calling thread (inherited by threads spawned afterwards).
pub(crate) fn block_signals() -> libc::sigset_t {
    // SAFETY: plain sigset manipulation on a local; pthread_sigmask on the current thread.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
        set
    }
}

/// Waits up to `timeout` for one of the signals in `set`; returns it.
pub(crate) fn wait_signal(set: &libc::sigset_t, timeout: Duration) -> Option<i32> {
    let ts =
        libc::timespec { tv_sec: timeout.as_secs() as libc::time_t, tv_nsec: timeout.subsec_nanos() as libc::c_long };
    // SAFETY: valid set and timespec; siginfo may be null.
    let r = unsafe { libc::sigtimedwait(set, std::ptr::null_mut(), &ts) };
    (r > 0).then_some(r)
}

/// `aeroplant run`: start, print the ready line, run until SIGINT / SIGTERM or the step limit,
/// shut down cleanly, print a summary line. Errors (config, model, transports) are returned
/// for `main` to print as one line with exit status 2.
pub fn run_cli(args: &RunArgs) -> Result<()> {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let set = block_signals();
    let daemon = Daemon::start(args)?;
    println!("{}", daemon.info.ready_line());
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let mut signal = None;
    while !daemon.is_finished() {
        if let Some(s) = wait_signal(&set, Duration::from_millis(100)) {
            signal = Some(s);
            break;
        }
    }
    let rep = daemon.stop()?;
    let why = match (signal, rep.run.end) {
        (Some(libc::SIGINT), _) => "SIGINT".to_string(),
        (Some(libc::SIGTERM), _) => "SIGTERM".to_string(),
        (_, e) => format!("{e:?}"),
    };
    let st = &rep.run.status;
    println!(
        "aeroplant: stopped ({why}) at step {} of epoch {}, {} states published, {} commands accepted, {} rejected{}",
        st.step_index,
        st.epoch,
        st.states_published,
        st.commands.commands_accepted,
        st.commands.rejected(),
        if rep.zenoh_closed { "" } else { "; zenoh close timed out" }
    );
    let _ = std::io::stdout().flush();
    let t = &st.timing;
    let free_running = st.flags & (crate::runtime::io::flags::LOCKSTEP | crate::runtime::io::flags::BATCH) == 0;
    if t.ticks > 0 && free_running {
        eprintln!(
            "aeroplant: timing: {} ticks, {} deadline misses ({} host stalls), lateness p99.9 {:.1} us, max {:.1} us",
            t.ticks,
            t.deadline_misses,
            t.host_stall_misses,
            t.lateness_ns.p999 as f64 * 1e-3,
            t.lateness_ns.max as f64 * 1e-3
        );
    }
    if let Some(f) = &st.flight {
        eprintln!(
            "aeroplant: flight: V = {} m/s, rho = {:.5} kg/m3 (model at V = {} m/s), {} model updates, the last one {:.1} ms{}",
            f.v_m_s,
            f.rho_kg_m3,
            f.model_v_m_s,
            f.model_updates,
            f.last_update_ns as f64 * 1e-6,
            if f.held.is_empty() { String::new() } else { format!("; held: {}", f.held.as_str()) }
        );
    }
    if let RunEnd::Fault(t) = rep.run.end {
        bail!("runtime fault: deadline missed at tick {} (overrun_policy = fault)", t.index);
    }
    Ok(())
}
