//! `aeroplant foxglove`: command-line arguments → validated [`BridgeSettings`] (the plant id
//! and zenoh endpoint default to those of the configuration `aeroplant run` would use, so the
//! two commands without arguments find each other), then the bridge until SIGINT / SIGTERM.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use aeroplant_proto::client::ZenohOptions;
use anyhow::{anyhow, bail, Result};
use clap::Args;

use super::{BridgeReady, BridgeSettings, DEFAULT_PORT};
use crate::config::Overrides;

/// Arguments of `aeroplant foxglove`.
#[derive(Debug, Clone, Args)]
pub struct FoxgloveArgs {
    /// Plant configuration whose plant id and zenoh listen endpoint to follow. Default: as
    /// `aeroplant run` (config/plant.toml of the source tree, else the built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Plant id to follow. Default: the configuration's.
    #[arg(long)]
    pub plant_id: Option<String>,
    /// zenoh endpoint to connect to (the plant's listen endpoint or a router). Default: the
    /// configuration's first listen endpoint, else its first connect endpoint.
    #[arg(long)]
    pub zenoh_connect: Option<String>,
    /// zenoh JSON5 config file for the bridge's own session (e.g. TLS, credentials).
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Address the Foxglove WebSocket server binds; loopback unless you choose otherwise.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// WebSocket port (Foxglove's default 8765; 0 = any free port, printed on the ready line).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    pub port: u16,
    /// Send every N-th state (1 = every state, at the plant rate).
    #[arg(long, default_value_t = 1)]
    pub decimate: u32,
    /// How long to wait for the plant at start, s.
    #[arg(long, default_value_t = 10.0)]
    pub wait_s: f64,
}

impl FoxgloveArgs {
    /// Validates the arguments against the configuration.
    pub fn settings(&self) -> Result<BridgeSettings> {
        if self.decimate == 0 {
            bail!("--decimate: must be ≥ 1");
        }
        if !(self.wait_s.is_finite() && self.wait_s > 0.0) {
            bail!("--wait-s: must be > 0, got {}", self.wait_s);
        }
        crate::daemon::check_zenoh_config(self.zenoh_config.as_deref())?;
        let o = Overrides { plant_id: self.plant_id.clone(), ..Overrides::default() };
        let (cfg, file) = crate::daemon::load_run_config(self.config.as_deref(), &o)?;
        let endpoint = plant_endpoint(&cfg, file.as_deref(), self.zenoh_connect.as_deref())?;
        let mut zenoh = ZenohOptions::client(&endpoint);
        zenoh.config_file = self.zenoh_config.clone();
        zenoh.open_timeout = Duration::from_secs_f64(self.wait_s);
        Ok(BridgeSettings {
            plant_id: cfg.plant_id.clone(),
            zenoh,
            host: self.host.clone(),
            port: self.port,
            decimate: self.decimate,
        })
    }
}

/// The zenoh endpoint a client of the plant connects to: `flag` (`--zenoh-connect`), else the
/// configuration's first listen endpoint, else its first connect endpoint. `file` names the
/// configuration in the error (None: the built-in defaults).
pub(crate) fn plant_endpoint(
    cfg: &crate::config::PlantSpec,
    file: Option<&std::path::Path>,
    flag: Option<&str>,
) -> Result<String> {
    if let Some(e) = flag {
        return Ok(e.to_string());
    }
    let z = &cfg.transports.zenoh;
    z.listen.first().or(z.connect.first()).cloned().ok_or_else(|| {
        let from = file.map_or_else(|| "the built-in defaults".to_string(), |f| f.display().to_string());
        anyhow!("{from}: [transports.zenoh] has no listen or connect endpoint; give --zenoh-connect")
    })
}

/// `aeroplant foxglove`: prints a ready line (`foxglove: ws://HOST:PORT ...`), serves until
/// SIGINT / SIGTERM, prints a summary line.
pub fn run_cli(args: &FoxgloveArgs) -> Result<()> {
    let settings = args.settings()?;
    let set = crate::daemon::block_signals();
    let stop = Arc::new(AtomicBool::new(false));
    let st = stop.clone();
    let watcher = std::thread::spawn(move || {
        while !st.load(Ordering::Relaxed) {
            if crate::daemon::wait_signal(&set, Duration::from_millis(100)).is_some() {
                st.store(true, Ordering::Relaxed);
            }
        }
    });
    let ready = |r: &BridgeReady| {
        use std::io::Write;
        println!(
            "foxglove: ws://{}:{} serving plant '{}' ({} channels: {}); open it in Foxglove (Open connection → Foxglove WebSocket)",
            r.host,
            r.port,
            settings.plant_id,
            r.topics.len(),
            r.topics.join(" ")
        );
        let _ = std::io::stdout().flush();
    };
    let result = super::run(&settings, &stop, ready);
    stop.store(true, Ordering::Relaxed);
    let _ = watcher.join();
    let rep = result.map_err(|e| anyhow!("{e}"))?;
    println!(
        "foxglove: stopped; {} states received, {} sent, {} commands and {} statuses seen",
        rep.states_received, rep.states_sent, rep.commands_seen, rep.statuses_seen
    );
    Ok(())
}
