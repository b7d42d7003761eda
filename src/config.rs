//! The plant configuration file (`config/plant.toml`) of `aeroplant run` and `aeroplant
//! simulate`: parsed into raw structs with `deny_unknown_fields`, command-line overrides applied
//! to the raw values ([`Overrides`]), then validated once into typed settings. Every error names
//! the file and the key, e.g. `plant.toml: [actuators.aileron_L] bandwidth_rad_s: must be > 0,
//! got -3`, or the flag when the value came from the command line (`--mode: expected ...`).
//!
//! Owns no behaviour: it only turns text into [`PlantSpec`], from which the plant options,
//! actuator specs, runtime settings ([`RuntimeSettings`]: the runtime knows nothing of this
//! file), recorder settings and transport settings are derived.
//!
//! Keys (see `config/plant.toml` for a commented example):
//!
//! | key | type | default |
//! |---|---|---|
//! | `plant_id` | string, one zenoh key chunk | `"plant0"` |
//! | `model` | path to the assembled-model artifact (relative to the config file) | none |
//! | `rate_hz` | > 0 | required |
//! | `mode` | `free_running` \| `lockstep` \| `batch` (the protocol's names) | `free_running` |
//! | `overrun_policy` | `skip` \| `catch-up` \| `fault` | `skip` |
//! | `wait` | how free-running waits for a deadline: `sleep` \| `sleep-spin` \| `slices` \| `slices-spin` (see `runtime::pacer`, `docs/pacing.md`) | `slices-spin` |
//! | `spin_margin_us`, `sleep_slice_us` | > 0: the spin margin of `sleep-spin` (200) and of `slices-spin` (100, at most a quarter of the period), the slice of `slices` and `slices-spin` (100) | see left |
//! | `allow_unstable` | bool | false |
//! | `state_decimation` | publish every N-th step, ≥ 1 | 1 |
//! | `[realtime]` | `sched_fifo`, `priority` (1–99), `mlockall`, `cpu` | on ([`DEFAULT_SCHED_FIFO`]), 80, off ([`DEFAULT_MLOCKALL`]), none |
//! | `[actuators.default]`, `[actuators.<surface>]` | `order` (2\|3), `bandwidth_rad_s`, `a0`/`a1`/`a2` (order 3), `zeta` (order 2), `min_rad`, `max_rad`, `rate_rad_s`, `trim_rad` | order 3, 20 rad/s Butterworth, ±0.349 rad, 1.047 rad/s, 0 |
//! | `[engine]` | the throttle channel of a model with an engine (`[thrust]` in its case): `lag_s` > 0, `trim_throttle`, `min_throttle`, `max_throttle` (0 ≤ min < max ≤ 1, trim within) | the case's lag, the trim throttle of the model's condition, 0, 1 |
//! | `[watchdog]` | `timeout_ms` > 0, `policy` `hold-last` \| `return-to-trim` \| `zero` | 100, return-to-trim |
//! | `[divergence]` | `max_state_norm` > 0 | 1e6 |
//! | `[recording]` | `csv`, `mcap` (paths), `ring_capacity` (rows) | none, none, 8192 |
//! | `[transports.zenoh]` | `enabled`, `mode` (`peer`\|`client`\|`router`), `listen`, `connect` (endpoint lists), `config_file` | false, peer, [], [], none |
//! | `[transports.iceoryx2]` | `enabled` | false |
//! | `[schedule]` | the flight condition over sim time: `file` (CSV `t_s,V_m_s[,altitude_m\|,rho_kg_m3]`, relative to the config file) or inline `t_s`, `V_m_s`, `altitude_m` \| `rho_kg_m3` arrays; needs an artifact with a model family (`docs/envelope.md`) | none |
//!
//! Per-surface actuator overrides are merged key by key over `[actuators.default]`; giving
//! `bandwidth_rad_s` in an override drops the default's `a0/a1/a2` and vice versa. For order 2,
//! `bandwidth_rad_s` is the natural frequency ωn.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::plant::actuator::{
    ActuatorDynamics, ActuatorLimits, ActuatorSpec, DEFAULT_BANDWIDTH_RAD_S, DEFAULT_MAX_RAD, DEFAULT_MIN_RAD,
    DEFAULT_RATE_RAD_S, DEFAULT_ZETA,
};
use crate::plant::discrete::{DiscretePlant, PlantError, PlantOptions};
use crate::runtime::{
    Mode, OverrunPolicy, RealtimeSettings, RecorderSettings, RuntimeSettings, WaitParams, WaitStrategy, WatchdogPolicy,
    WatchdogSettings,
};
use crate::statespace::ContinuousModel;

use crate::defaults as d;
pub use crate::defaults::{
    MAX_STATE_NORM as DEFAULT_MAX_STATE_NORM, MLOCKALL as DEFAULT_MLOCKALL, SCHED_FIFO as DEFAULT_SCHED_FIFO,
};

/// A configuration error: file, optional `[section]`, key, message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigError {
    /// Reading the file failed.
    Io { file: String, message: String },
    /// TOML syntax, type mismatch or unknown key (the message from the TOML parser names the
    /// key and the line).
    Parse { file: String, message: String },
    /// A value that parsed but is not valid.
    Invalid { file: String, section: Option<String>, key: String, message: String },
    /// A command-line value (an [`Overrides`] field) that is not valid: the flag and why.
    Flag { flag: String, message: String },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Io { file, message } => write!(f, "{file}: {message}"),
            ConfigError::Parse { file, message } => write!(f, "{file}: {}", message.trim_end()),
            ConfigError::Invalid { file, section: Some(s), key, message } if key.is_empty() => {
                write!(f, "{file}: [{s}]: {message}")
            }
            ConfigError::Invalid { file, section: Some(s), key, message } => {
                write!(f, "{file}: [{s}] {key}: {message}")
            }
            ConfigError::Invalid { file, section: None, key, message } => {
                write!(f, "{file}: {key}: {message}")
            }
            ConfigError::Flag { flag, message } => write!(f, "{flag}: {message}"),
        }
    }
}

impl std::error::Error for ConfigError {}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    plant_id: Option<String>,
    model: Option<String>,
    rate_hz: Option<f64>,
    mode: Option<String>,
    overrun_policy: Option<String>,
    wait: Option<String>,
    spin_margin_us: Option<f64>,
    sleep_slice_us: Option<f64>,
    allow_unstable: Option<bool>,
    state_decimation: Option<i64>,
    realtime: Option<RawRealtime>,
    actuators: Option<BTreeMap<String, RawActuator>>,
    engine: Option<RawEngine>,
    watchdog: Option<RawWatchdog>,
    divergence: Option<RawDivergence>,
    recording: Option<RawRecording>,
    transports: Option<RawTransports>,
    turbulence: Option<crate::disturbance::TurbulenceConfig>,
    gust: Option<Vec<crate::disturbance::GustConfig>>,
    schedule: Option<crate::envelope::schedule::RawSchedule>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawRealtime {
    sched_fifo: Option<bool>,
    priority: Option<i64>,
    mlockall: Option<bool>,
    cpu: Option<i64>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawActuator {
    order: Option<i64>,
    bandwidth_rad_s: Option<f64>,
    a0: Option<f64>,
    a1: Option<f64>,
    a2: Option<f64>,
    zeta: Option<f64>,
    min_rad: Option<f64>,
    max_rad: Option<f64>,
    rate_rad_s: Option<f64>,
    trim_rad: Option<f64>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawEngine {
    lag_s: Option<f64>,
    trim_throttle: Option<f64>,
    min_throttle: Option<f64>,
    max_throttle: Option<f64>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawWatchdog {
    timeout_ms: Option<f64>,
    policy: Option<String>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawDivergence {
    max_state_norm: Option<f64>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawRecording {
    csv: Option<String>,
    mcap: Option<String>,
    ring_capacity: Option<i64>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawTransports {
    zenoh: Option<RawZenoh>,
    iceoryx2: Option<RawIceoryx2>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawZenoh {
    enabled: Option<bool>,
    mode: Option<String>,
    listen: Option<Vec<String>>,
    connect: Option<Vec<String>>,
    config_file: Option<String>,
}

#[derive(Debug, Deserialize, Default, Clone)]
#[serde(deny_unknown_fields)]
struct RawIceoryx2 {
    enabled: Option<bool>,
}

/// zenoh session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ZenohMode {
    #[default]
    Peer,
    Client,
    Router,
}

impl ZenohMode {
    pub fn as_str(&self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// `[transports.zenoh]`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ZenohSettings {
    pub enabled: bool,
    pub mode: ZenohMode,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub config_file: Option<PathBuf>,
}

/// `[transports]`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TransportSettings {
    pub zenoh: ZenohSettings,
    pub iceoryx2_enabled: bool,
}

/// Actuator settings: the default spec and the merged per-surface overrides, and the engine's.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ActuatorSettings {
    pub default: ActuatorSpec,
    pub per_surface: BTreeMap<String, ActuatorSpec>,
    pub engine: EngineSettings,
}

/// `[engine]`: the throttle channel's actuator, a first-order lag (see
/// [`crate::plant::actuator`]) in throttle (fraction of full thrust). `None`: the model's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineSettings {
    pub lag_s: Option<f64>,
    pub trim_throttle: Option<f64>,
    pub min_throttle: f64,
    pub max_throttle: f64,
}

impl Default for EngineSettings {
    fn default() -> Self {
        EngineSettings {
            lag_s: None,
            trim_throttle: None,
            min_throttle: d::THROTTLE_MIN,
            max_throttle: d::THROTTLE_MAX,
        }
    }
}

impl EngineSettings {
    /// The throttle's actuator for a model whose engine is `t`. Its rate limit is the lag's
    /// fastest rate, a full-range step: (max − min)/τ (a first-order state has no rate to clamp).
    pub fn spec(&self, t: &crate::statespace::ThrustInput) -> ActuatorSpec {
        let lag_s = self.lag_s.unwrap_or(t.lag_s);
        ActuatorSpec {
            dynamics: ActuatorDynamics::FirstOrder { tau_s: lag_s },
            limits: ActuatorLimits {
                min: self.min_throttle,
                max: self.max_throttle,
                rate: (self.max_throttle - self.min_throttle) / lag_s,
            },
            trim: self.trim_throttle.unwrap_or(t.trim_throttle),
        }
    }
}

/// The validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSpec {
    /// File name used in messages (e.g. `plant.toml`).
    pub source: String,
    pub plant_id: String,
    /// Model artifact path, resolved against the config file's directory.
    pub model: Option<PathBuf>,
    pub rate_hz: f64,
    pub mode: Mode,
    pub overrun_policy: OverrunPolicy,
    pub wait: WaitStrategy,
    pub allow_unstable: bool,
    pub state_decimation: u32,
    pub realtime: RealtimeSettings,
    pub actuators: ActuatorSettings,
    pub watchdog: WatchdogSettings,
    pub max_state_norm: f64,
    pub recording: RecorderSettings,
    pub transports: TransportSettings,
    /// `[turbulence]` and `[[gust]]`: what the plant flies through (needs a model with gust
    /// inputs). Checked against the model and the trim airspeed by [`PlantSpec::gust_input`].
    pub disturbance: crate::disturbance::DisturbanceConfig,
    /// `[schedule]`: the flight condition over sim time (needs a model artifact with a model
    /// family).
    pub schedule: Option<crate::envelope::Schedule>,
}

/// Command-line values that replace the file's. They are written into the raw configuration
/// before validation, so they pass through the same checks and defaults as the file's values,
/// and an invalid one is reported under its flag (`--mode: expected one of ...`). Paths are
/// taken relative to the working directory (the file's are relative to the file).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `--plant-id`
    pub plant_id: Option<String>,
    /// `--rate` (Hz)
    pub rate_hz: Option<f64>,
    /// `--mode`
    pub mode: Option<String>,
    /// `--decimation`
    pub state_decimation: Option<u32>,
    /// `--allow-unstable` (true only; the file's value otherwise)
    pub allow_unstable: bool,
    /// `--csv`, `--mcap`
    pub csv: Option<PathBuf>,
    pub mcap: Option<PathBuf>,
    /// `--zenoh` / `--no-zenoh` (also implied true by the other zenoh flags)
    pub zenoh_enabled: Option<bool>,
    /// `--zenoh-mode`
    pub zenoh_mode: Option<String>,
    /// `--zenoh-listen` (replaces the file's list when not empty)
    pub zenoh_listen: Vec<String>,
    /// `--zenoh-connect` (replaces the file's list when not empty)
    pub zenoh_connect: Vec<String>,
    /// `--zenoh-config`
    pub zenoh_config_file: Option<PathBuf>,
    /// `--iceoryx2` / `--no-iceoryx2`
    pub iceoryx2_enabled: Option<bool>,
}

/// (section, key) of the configuration → the flag that overrode it.
type FlagMap = Vec<(Option<&'static str>, &'static str, &'static str)>;

fn path_text(p: &Path) -> String {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()).to_string_lossy().into_owned()
}

impl Overrides {
    /// Writes the overrides into `raw`; returns which keys came from which flag.
    fn apply(&self, raw: &mut RawConfig) -> FlagMap {
        let mut flags: FlagMap = Vec::new();
        let mut set = |section, key, flag| flags.push((section, key, flag));
        if let Some(v) = &self.plant_id {
            raw.plant_id = Some(v.clone());
            set(None, "plant_id", "--plant-id");
        }
        if let Some(v) = self.rate_hz {
            raw.rate_hz = Some(v);
            set(None, "rate_hz", "--rate");
        }
        if let Some(v) = &self.mode {
            raw.mode = Some(v.clone());
            set(None, "mode", "--mode");
        }
        if let Some(v) = self.state_decimation {
            raw.state_decimation = Some(i64::from(v));
            set(None, "state_decimation", "--decimation");
        }
        if self.allow_unstable {
            raw.allow_unstable = Some(true);
        }
        let rec = raw.recording.get_or_insert_with(RawRecording::default);
        if let Some(p) = &self.csv {
            rec.csv = Some(path_text(p));
            set(Some("recording"), "csv", "--csv");
        }
        if let Some(p) = &self.mcap {
            rec.mcap = Some(path_text(p));
            set(Some("recording"), "mcap", "--mcap");
        }
        let tr = raw.transports.get_or_insert_with(RawTransports::default);
        let z = tr.zenoh.get_or_insert_with(RawZenoh::default);
        let zs = Some("transports.zenoh");
        if !self.zenoh_listen.is_empty() {
            z.listen = Some(self.zenoh_listen.clone());
            set(zs, "listen", "--zenoh-listen");
        }
        if !self.zenoh_connect.is_empty() {
            z.connect = Some(self.zenoh_connect.clone());
            set(zs, "connect", "--zenoh-connect");
        }
        if let Some(m) = &self.zenoh_mode {
            z.mode = Some(m.clone());
            set(zs, "mode", "--zenoh-mode");
        }
        if let Some(p) = &self.zenoh_config_file {
            z.config_file = Some(path_text(p));
            set(zs, "config_file", "--zenoh-config");
        }
        if let Some(e) = self.zenoh_enabled {
            z.enabled = Some(e);
        }
        if let Some(e) = self.iceoryx2_enabled {
            tr.iceoryx2.get_or_insert_with(RawIceoryx2::default).enabled = Some(e);
        }
        flags
    }
}

struct Ctx<'a> {
    file: &'a str,
    flags: FlagMap,
}

impl Ctx<'_> {
    fn err(&self, section: Option<&str>, key: &str, message: impl Into<String>) -> ConfigError {
        if let Some((_, _, flag)) = self.flags.iter().find(|(s, k, _)| *s == section && *k == key) {
            return ConfigError::Flag { flag: flag.to_string(), message: message.into() };
        }
        ConfigError::Invalid {
            file: self.file.to_string(),
            section: section.map(str::to_string),
            key: key.to_string(),
            message: message.into(),
        }
    }
}

fn one_of<T: Copy>(
    ctx: &Ctx,
    section: Option<&str>,
    key: &str,
    v: &str,
    options: &[(&str, T)],
) -> Result<T, ConfigError> {
    options.iter().find(|(s, _)| *s == v).map(|(_, t)| *t).ok_or_else(|| {
        let names: Vec<&str> = options.iter().map(|(s, _)| *s).collect();
        ctx.err(section, key, format!("expected one of {}, got \"{v}\"", names.join(" | ")))
    })
}

fn positive(ctx: &Ctx, section: Option<&str>, key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ctx.err(section, key, format!("must be > 0, got {v}")))
    }
}

fn finite(ctx: &Ctx, section: Option<&str>, key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ctx.err(section, key, format!("must be finite, got {v}")))
    }
}

/// Overlays `o` on `base` key by key (dynamics keys: bandwidth and coefficients replace each
/// other).
fn merge(base: &RawActuator, o: &RawActuator) -> RawActuator {
    let mut m = base.clone();
    if o.order.is_some() {
        m.order = o.order;
    }
    if o.bandwidth_rad_s.is_some() {
        m.bandwidth_rad_s = o.bandwidth_rad_s;
        m.a0 = None;
        m.a1 = None;
        m.a2 = None;
    }
    if o.a0.is_some() || o.a1.is_some() || o.a2.is_some() {
        m.bandwidth_rad_s = None;
        m.a0 = o.a0;
        m.a1 = o.a1;
        m.a2 = o.a2;
    }
    macro_rules! take {
        ($($f:ident),*) => { $( if o.$f.is_some() { m.$f = o.$f; } )* };
    }
    take!(zeta, min_rad, max_rad, rate_rad_s, trim_rad);
    m
}

fn actuator_spec(ctx: &Ctx, section: &str, r: &RawActuator) -> Result<ActuatorSpec, ConfigError> {
    let s = Some(section);
    let order = r.order.unwrap_or(d::ACTUATOR_ORDER);
    let coeffs = [("a0", r.a0), ("a1", r.a1), ("a2", r.a2)];
    let any_coeff = coeffs.iter().any(|(_, v)| v.is_some());
    let dynamics = match order {
        3 => {
            if r.zeta.is_some() {
                return Err(ctx.err(s, "zeta", "only for order = 2"));
            }
            if any_coeff {
                if r.bandwidth_rad_s.is_some() {
                    return Err(ctx.err(s, "bandwidth_rad_s", "give either bandwidth_rad_s or a0/a1/a2, not both"));
                }
                let mut v = [0.0; 3];
                for (i, (k, c)) in coeffs.iter().enumerate() {
                    let c = c.ok_or_else(|| ctx.err(s, k, "missing (a0, a1 and a2 must be given together)"))?;
                    v[i] = positive(ctx, s, k, c)?;
                }
                let d = ActuatorDynamics::ThirdOrder { a0: v[0], a1: v[1], a2: v[2] };
                d.validate().map_err(|m| ctx.err(s, "a0/a1/a2", m.trim_start_matches("a0/a1/a2: ")))?;
                d
            } else {
                let bw = r.bandwidth_rad_s.unwrap_or(DEFAULT_BANDWIDTH_RAD_S);
                ActuatorDynamics::third_order_butterworth(positive(ctx, s, "bandwidth_rad_s", bw)?)
            }
        }
        2 => {
            if let Some((k, _)) = coeffs.iter().find(|(_, v)| v.is_some()) {
                return Err(ctx.err(s, k, "only for order = 3 (order 2 uses bandwidth_rad_s = ωn and zeta)"));
            }
            let wn = r.bandwidth_rad_s.unwrap_or(DEFAULT_BANDWIDTH_RAD_S);
            let wn = positive(ctx, s, "bandwidth_rad_s", wn)?;
            let zeta = positive(ctx, s, "zeta", r.zeta.unwrap_or(DEFAULT_ZETA))?;
            ActuatorDynamics::second_order(wn, zeta)
        }
        o => return Err(ctx.err(s, "order", format!("must be 2 or 3, got {o}"))),
    };
    let min = finite(ctx, s, "min_rad", r.min_rad.unwrap_or(DEFAULT_MIN_RAD))?;
    let max = finite(ctx, s, "max_rad", r.max_rad.unwrap_or(DEFAULT_MAX_RAD))?;
    if max <= min {
        return Err(ctx.err(s, "max_rad", format!("must be > min_rad ({min}), got {max}")));
    }
    let rate = positive(ctx, s, "rate_rad_s", r.rate_rad_s.unwrap_or(DEFAULT_RATE_RAD_S))?;
    let trim = finite(ctx, s, "trim_rad", r.trim_rad.unwrap_or(d::ACTUATOR_TRIM_RAD))?;
    if trim < min || trim > max {
        return Err(ctx.err(s, "trim_rad", format!("must lie within [min_rad, max_rad] = [{min}, {max}], got {trim}")));
    }
    Ok(ActuatorSpec { dynamics, limits: ActuatorLimits { min, max, rate }, trim })
}

/// The protocol's plant-id rule (`aeroplant_proto::PlantId`).
fn check_plant_id(ctx: &Ctx, id: &str) -> Result<(), ConfigError> {
    aeroplant_proto::PlantId::new(id).map(|_| ()).map_err(|e| ctx.err(None, "plant_id", e.to_string()))
}

fn resolve(base: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// A TOML syntax, type or unknown-key error on one line: `[section] key (line N): message`
/// (the parser's own rendering spans several lines with a source excerpt).
fn parse_error(file: &str, text: &str, e: &toml::de::Error) -> ConfigError {
    let mut at = Vec::new();
    // (An empty span at 0 or one over the whole document, e.g. a missing key, has no useful line.)
    if let Some(span) = e.span().filter(|s| !(s.start == 0 && (s.end == 0 || s.end >= text.trim_end().len()))) {
        let (section, line, key) = crate::io::case::locate(text, span.start);
        at.extend(section.map(|s| format!("[{s}]")));
        at.extend(key);
        at.push(if at.is_empty() { format!("line {line}") } else { format!("(line {line})") });
    }
    let message = e.message().replace('\n', " ");
    let message = if at.is_empty() { message } else { format!("{}: {message}", at.join(" ")) };
    ConfigError::Parse { file: file.to_string(), message }
}

/// Parses and validates config text. `file` names the source in messages (use the file name,
/// e.g. `plant.toml`); relative paths in the file are resolved against `base_dir`.
pub fn parse_config(text: &str, file: &str, base_dir: &Path) -> Result<PlantSpec, ConfigError> {
    parse_config_with(text, file, base_dir, &Overrides::default())
}

/// [`parse_config`] with command-line [`Overrides`] applied before validation.
pub fn parse_config_with(
    text: &str,
    file: &str,
    base_dir: &Path,
    overrides: &Overrides,
) -> Result<PlantSpec, ConfigError> {
    let raw: RawConfig = toml::from_str(text).map_err(|e| parse_error(file, text, &e))?;
    from_raw(raw, file, base_dir, overrides)
}

/// The name of the built-in configuration in messages.
pub const BUILTIN_SOURCE: &str = "<built-in defaults>";

/// The plant spec when no configuration file is given (`aeroplant run`, `simulate`, `fmu`
/// without `--config`): every default of [`crate::defaults`], the step rate
/// [`crate::defaults::RATE_HZ`] and both transports on
/// ([`crate::defaults::RUN_WITHOUT_FILE_TRANSPORTS`]), with `overrides` applied as for a file.
pub fn builtin_with(overrides: &Overrides) -> Result<PlantSpec, ConfigError> {
    let on = Some(d::RUN_WITHOUT_FILE_TRANSPORTS);
    let raw = RawConfig {
        rate_hz: Some(d::RATE_HZ),
        transports: Some(RawTransports {
            zenoh: Some(RawZenoh { enabled: on, ..Default::default() }),
            iceoryx2: Some(RawIceoryx2 { enabled: on }),
        }),
        ..Default::default()
    };
    from_raw(raw, BUILTIN_SOURCE, Path::new("."), overrides)
}

/// A configuration file at `path`, or the built-in one ([`builtin_with`]) when `None`.
pub fn load_or_builtin(path: Option<&Path>, overrides: &Overrides) -> Result<PlantSpec, ConfigError> {
    match path {
        Some(p) => load_config_with(p, overrides),
        None => builtin_with(overrides),
    }
}

fn from_raw(raw: RawConfig, file: &str, base_dir: &Path, overrides: &Overrides) -> Result<PlantSpec, ConfigError> {
    if *overrides == Overrides::default() {
        return validate(raw, Ctx { file, flags: Vec::new() }, base_dir);
    }
    // The file as written must be valid too (a flag hides a broken value only until the flag
    // is dropped), then the file with the flags applied.
    validate(raw.clone(), Ctx { file, flags: Vec::new() }, base_dir)?;
    let mut raw = raw;
    let flags = overrides.apply(&mut raw);
    validate(raw, Ctx { file, flags }, base_dir)
}

/// Raw configuration → typed settings: every check and every default.
fn validate(raw: RawConfig, ctx: Ctx<'_>, base_dir: &Path) -> Result<PlantSpec, ConfigError> {
    let file = ctx.file;

    let plant_id = raw.plant_id.unwrap_or_else(|| d::PLANT_ID.to_string());
    check_plant_id(&ctx, &plant_id)?;
    let model = match raw.model {
        Some(m) if m.trim().is_empty() => return Err(ctx.err(None, "model", "must be a non-empty path")),
        Some(m) => Some(resolve(base_dir, &m)),
        None => None,
    };
    let rate_hz = raw.rate_hz.ok_or_else(|| ctx.err(None, "rate_hz", "missing (required)"))?;
    let rate_hz = positive(&ctx, None, "rate_hz", rate_hz)?;
    if rate_hz > d::MAX_RATE_HZ {
        return Err(ctx.err(None, "rate_hz", format!("must be ≤ {:e}, got {rate_hz}", d::MAX_RATE_HZ)));
    }
    let mode = match raw.mode.as_deref() {
        None => d::MODE,
        Some(m) => one_of(&ctx, None, "mode", m, &Mode::ALL.map(|m| (m.as_str(), m)))?,
    };
    let overrun_policy = one_of(
        &ctx,
        None,
        "overrun_policy",
        raw.overrun_policy.as_deref().unwrap_or(d::OVERRUN_POLICY),
        &OverrunPolicy::ALL.map(|p| (p.as_str(), p)),
    )?;
    // The file's slice and margin (each strategy's default where absent), checked whichever
    // strategy is chosen.
    let us = |v: f64| (v * 1e3).round() as u64;
    let params = WaitParams {
        slice_ns: raw.sleep_slice_us.map(|v| positive(&ctx, None, "sleep_slice_us", v).map(us)).transpose()?,
        margin_ns: raw.spin_margin_us.map(|v| positive(&ctx, None, "spin_margin_us", v).map(us)).transpose()?,
    };
    let wait = one_of(
        &ctx,
        None,
        "wait",
        raw.wait.as_deref().unwrap_or(d::WAIT),
        &WaitStrategy::all(params).map(|w| (w.as_str(), w)),
    )?;
    let state_decimation = match raw.state_decimation {
        None => d::STATE_DECIMATION,
        Some(d) if (1..=u32::MAX as i64).contains(&d) => d as u32,
        Some(d) => return Err(ctx.err(None, "state_decimation", format!("must be ≥ 1, got {d}"))),
    };

    let rt = raw.realtime.unwrap_or_default();
    let sec = Some("realtime");
    let priority = rt.priority.map_or(Ok(d::SCHED_PRIORITY), |p| {
        i32::try_from(p).map_err(|_| ctx.err(sec, "priority", format!("must be in 1..=99, got {p}")))
    })?;
    if !(1..=99).contains(&priority) {
        return Err(ctx.err(sec, "priority", format!("must be in 1..=99, got {priority}")));
    }
    let cpu = match rt.cpu {
        None => None,
        Some(c) if (0..1024).contains(&c) => Some(c as usize),
        Some(c) => return Err(ctx.err(sec, "cpu", format!("must be in 0..1024, got {c}"))),
    };
    let realtime = RealtimeSettings {
        sched_fifo: rt.sched_fifo.unwrap_or(DEFAULT_SCHED_FIFO),
        priority,
        mlockall: rt.mlockall.unwrap_or(DEFAULT_MLOCKALL),
        cpu,
    };

    let mut acts = raw.actuators.unwrap_or_default();
    let raw_default = acts.remove("default").unwrap_or_default();
    let default = actuator_spec(&ctx, "actuators.default", &raw_default)?;
    let mut per_surface = BTreeMap::new();
    for (name, o) in &acts {
        let sec = format!("actuators.{name}");
        per_surface.insert(name.clone(), actuator_spec(&ctx, &sec, &merge(&raw_default, o))?);
    }

    let en = raw.engine.unwrap_or_default();
    let sec = Some("engine");
    let engine = EngineSettings {
        lag_s: en.lag_s.map(|v| positive(&ctx, sec, "lag_s", v)).transpose()?,
        trim_throttle: en.trim_throttle.map(|v| finite(&ctx, sec, "trim_throttle", v)).transpose()?,
        min_throttle: finite(&ctx, sec, "min_throttle", en.min_throttle.unwrap_or(d::THROTTLE_MIN))?,
        max_throttle: finite(&ctx, sec, "max_throttle", en.max_throttle.unwrap_or(d::THROTTLE_MAX))?,
    };
    if !(0.0 <= engine.min_throttle && engine.min_throttle < engine.max_throttle && engine.max_throttle <= 1.0) {
        return Err(ctx.err(
            sec,
            "max_throttle",
            format!(
                "must satisfy 0 <= min_throttle < max_throttle <= 1, got {} and {}",
                engine.min_throttle, engine.max_throttle
            ),
        ));
    }
    if let Some(t) = engine.trim_throttle {
        if !(engine.min_throttle..=engine.max_throttle).contains(&t) {
            return Err(ctx.err(
                sec,
                "trim_throttle",
                format!("must lie within [{}, {}], got {t}", engine.min_throttle, engine.max_throttle),
            ));
        }
    }

    let wd = raw.watchdog.unwrap_or_default();
    let sec = Some("watchdog");
    let timeout_ms = positive(&ctx, sec, "timeout_ms", wd.timeout_ms.unwrap_or(d::WATCHDOG_TIMEOUT_MS))?;
    let policy = one_of(
        &ctx,
        sec,
        "policy",
        wd.policy.as_deref().unwrap_or(d::WATCHDOG_POLICY),
        &WatchdogPolicy::ALL.map(|p| (p.as_str(), p)),
    )?;
    let watchdog = WatchdogSettings { timeout_ns: (timeout_ms * 1e6).round() as u64, policy };

    let dv = raw.divergence.unwrap_or_default();
    let max_state_norm =
        positive(&ctx, Some("divergence"), "max_state_norm", dv.max_state_norm.unwrap_or(DEFAULT_MAX_STATE_NORM))?;

    let rec = raw.recording.unwrap_or_default();
    let sec = Some("recording");
    let ring_rows = match rec.ring_capacity {
        None => d::RING_ROWS,
        Some(c) if (1..=10_000_000).contains(&c) => c as usize,
        Some(c) => return Err(ctx.err(sec, "ring_capacity", format!("must be in 1..=10000000 rows, got {c}"))),
    };
    let path_key = |k: &str, v: Option<String>| -> Result<Option<PathBuf>, ConfigError> {
        match v {
            Some(p) if p.trim().is_empty() => Err(ctx.err(sec, k, "must be a non-empty path")),
            Some(p) => Ok(Some(resolve(base_dir, &p))),
            None => Ok(None),
        }
    };
    let recording = RecorderSettings { csv: path_key("csv", rec.csv)?, mcap: path_key("mcap", rec.mcap)?, ring_rows };

    let tr = raw.transports.unwrap_or_default();
    let z = tr.zenoh.unwrap_or_default();
    let sec = Some("transports.zenoh");
    let zmode = match z.mode.as_deref() {
        None => ZenohMode::Peer,
        Some(m) => one_of(
            &ctx,
            sec,
            "mode",
            m,
            &[("peer", ZenohMode::Peer), ("client", ZenohMode::Client), ("router", ZenohMode::Router)],
        )?,
    };
    let endpoints = |k: &str, v: Option<Vec<String>>| -> Result<Vec<String>, ConfigError> {
        let v = v.unwrap_or_default();
        for e in &v {
            let ok = e.split_once('/').is_some_and(|(p, a)| !p.is_empty() && !a.is_empty());
            if !ok {
                return Err(ctx.err(
                    sec,
                    k,
                    format!("endpoint must look like <protocol>/<address>, e.g. tcp/127.0.0.1:7447, got \"{e}\""),
                ));
            }
        }
        Ok(v)
    };
    let zenoh = ZenohSettings {
        enabled: z.enabled.unwrap_or(false),
        mode: zmode,
        listen: endpoints("listen", z.listen)?,
        connect: endpoints("connect", z.connect)?,
        config_file: match z.config_file {
            Some(p) if p.trim().is_empty() => None,
            Some(p) => Some(resolve(base_dir, &p)),
            None => None,
        },
    };
    if zenoh.enabled && zenoh.mode == ZenohMode::Client && zenoh.connect.is_empty() {
        return Err(ctx.err(sec, "connect", "client mode needs at least one connect endpoint"));
    }
    let transports =
        TransportSettings { zenoh, iceoryx2_enabled: tr.iceoryx2.and_then(|i| i.enabled).unwrap_or(false) };

    Ok(PlantSpec {
        source: file.to_string(),
        plant_id,
        model,
        rate_hz,
        mode,
        overrun_policy,
        wait,
        allow_unstable: raw.allow_unstable.unwrap_or(d::ALLOW_UNSTABLE),
        state_decimation,
        realtime,
        actuators: ActuatorSettings { default, per_surface, engine },
        watchdog,
        max_state_norm,
        recording,
        transports,
        disturbance: crate::disturbance::DisturbanceConfig {
            turbulence: raw.turbulence,
            gust: raw.gust.unwrap_or_default(),
        },
        schedule: match &raw.schedule {
            None => None,
            Some(s) => Some(crate::envelope::Schedule::from_raw(s, base_dir).map_err(|e| {
                let m = e.to_string();
                let m = m.strip_prefix("schedule: [schedule]: ").unwrap_or(&m).to_string();
                ctx.err(Some("schedule"), if raw_schedule_file(s) { "file" } else { "t_s" }, m)
            })?),
        },
    })
}

fn raw_schedule_file(s: &crate::envelope::schedule::RawSchedule) -> bool {
    s.file.is_some()
}

/// Reads and validates a config file (messages name it by its file name).
pub fn load_config(path: &Path) -> Result<PlantSpec, ConfigError> {
    load_config_with(path, &Overrides::default())
}

/// [`load_config`] with command-line [`Overrides`] applied before validation.
pub fn load_config_with(path: &Path, overrides: &Overrides) -> Result<PlantSpec, ConfigError> {
    let file = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string());
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::Io { file: path.display().to_string(), message: e.to_string() })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_config_with(&text, &file, &base, overrides)
}

impl PlantSpec {
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// The configured turbulence and gusts as the plant's gust input (`None` when none are
    /// configured); an error naming the section when the model cannot take them.
    pub fn gust_input(
        &self,
        plant: &crate::plant::DiscretePlant,
    ) -> Result<Option<crate::plant::GustInput>, ConfigError> {
        let d = &self.disturbance;
        if d.turbulence.is_none() && d.gust.is_empty() {
            return Ok(None);
        }
        let section = if d.turbulence.is_some() { "turbulence" } else { "gust" };
        let ctx = Ctx { file: &self.source, flags: Vec::new() };
        let dist = d
            .build(plant.combined().airspeed_m_s, plant.dt_s())
            .map_err(|e| ctx.err(Some(section), "", e.to_string()))?;
        crate::plant::GustInput::new(dist, plant.gusts(), plant.dt_s())
            .map(Some)
            .map_err(|e| ctx.err(Some(section), "", e.to_string()))
    }

    /// One actuator spec per channel of `model`: per surface the override if present, else the
    /// default; for the engine's throttle the `[engine]` settings over the model's lag and trim
    /// throttle. An override for a surface the model does not have is an error naming the
    /// section.
    pub fn actuator_specs(&self, model: &ContinuousModel) -> Result<Vec<ActuatorSpec>, ConfigError> {
        let throttle = model.thrust.as_ref().map(|_| crate::model::THROTTLE_CHANNEL);
        let surfaces: Vec<String> = model.surfaces.iter().filter(|s| Some(s.as_str()) != throttle).cloned().collect();
        let ctx = Ctx { file: &self.source, flags: Vec::new() };
        if let Some(name) = self.actuators.per_surface.keys().find(|k| !surfaces.contains(k)) {
            let why = if Some(name.as_str()) == throttle {
                "the engine's throttle is set in [engine] (lag_s, trim_throttle, min_throttle, max_throttle)"
                    .to_string()
            } else {
                format!("no surface '{name}' in the model (surfaces: {})", surfaces.join(", "))
            };
            return Err(ctx.err(Some(&format!("actuators.{name}")), "", why));
        }
        Ok(model
            .surfaces
            .iter()
            .map(|s| match (&model.thrust, Some(s.as_str()) == throttle) {
                (Some(t), true) => self.actuators.engine.spec(t),
                _ => *self.actuators.per_surface.get(s).unwrap_or(&self.actuators.default),
            })
            .collect())
    }

    pub fn plant_options(&self) -> PlantOptions {
        PlantOptions { dt_s: self.dt_s(), allow_unstable: self.allow_unstable, max_state_norm: self.max_state_norm }
    }

    pub fn runtime_settings(&self) -> RuntimeSettings {
        RuntimeSettings {
            mode: self.mode,
            overrun_policy: self.overrun_policy,
            wait: self.wait,
            watchdog: self.watchdog,
            state_decimation: self.state_decimation,
            realtime: self.realtime,
            ..RuntimeSettings::default()
        }
    }

    /// Builds the discrete plant for `model` with this configuration.
    pub fn build_plant(&self, model: &ContinuousModel) -> Result<DiscretePlant, BuildError> {
        let specs = self.actuator_specs(model)?;
        Ok(DiscretePlant::new(model, &specs, self.plant_options())?)
    }
}

/// [`PlantSpec::build_plant`] failure.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Plant(#[from] PlantError),
}

impl BuildError {
    /// The one-line message: a config error names its file and key already; a plant error
    /// (e.g. an unstable discrete system) is prefixed with `model`, which names the model file.
    pub fn naming(&self, model: &str) -> String {
        match self {
            BuildError::Config(e) => e.to_string(),
            BuildError::Plant(e) => format!("{model}: {e}"),
        }
    }
}
