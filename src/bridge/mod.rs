//! The live view (`aeroplant foxglove`): a Foxglove WebSocket server (protocol
//! `foxglove.websocket.v1`, served by the official `foxglove` crate) that follows a running
//! plant over zenoh and republishes it on the channels of [`crate::channels`]: states, modal
//! coordinates, surfaces, sensors, gust angles, the last command, flags, Status and Info, with
//! the same topics and JSON Schemas as the MCAP recordings.
//!
//! # Why a separate process on zenoh, not a server inside the daemon
//!
//! * The real-time loop cannot wait on it, by construction: the bridge is an ordinary zenoh
//!   subscriber of the plant (the daemon's I/O thread already publishes states for any
//!   subscriber, off the real-time thread, and only while one matches). A slow or stuck Foxglove
//!   client fills the bridge's queues, not the plant's.
//! * Nothing of the bridge (tokio, websockets, JSON encoding per state) runs in the plant
//!   process: its CPU is its own, and a crash of the bridge cannot take the plant down.
//! * It follows any plant zenoh reaches, on this host or another, and several bridges or none
//!   may run; a plant restart (new `boot_id`) is followed (Info is re-read).
//!
//! # What is sent
//!
//! Every state the plant publishes becomes one message on each output channel and one on
//! `flags` (or every `decimate`-th state); each zenoh command seen on the plant's command key
//! becomes a `command` message (commands over iceoryx2 are not visible to a zenoh observer: the
//! `delta_<surface>` outputs and `cmd_seq_applied` show their effect); each Status becomes a
//! `status` message and Info is re-sent every second (a client that connects later gets it).
//! Messages are encoded only for channels that have a subscriber. Log times are the plant's
//! simulated time continued across resets ([`crate::channels::Timeline`]); the server declares
//! Foxglove's `time` capability and broadcasts that clock, so the app's time follows the plant.

pub mod args;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use aeroplant_proto::client::{PlantClient, ZenohOptions, ZenohTransport};
use aeroplant_proto::keys::PlantKeys;
use aeroplant_proto::{decode_command, decode_json, Counters, Info, State, Status, Timing};
use zenoh::handlers::RingChannel;
use zenoh::Wait;

use crate::channels::{document_spec, ChannelSpec, Channels, Kind, Timeline};

/// Foxglove's default WebSocket port.
pub const DEFAULT_PORT: u16 = 8765;
/// How often Info is re-sent.
const INFO_PERIOD: Duration = Duration::from_secs(1);
/// How often the server time is broadcast (at most).
const TIME_PERIOD: Duration = Duration::from_millis(50);

/// Validated bridge settings.
#[derive(Debug, Clone)]
pub struct BridgeSettings {
    pub plant_id: String,
    /// How to reach the plant (client mode to the plant's listen endpoint by default).
    pub zenoh: ZenohOptions,
    /// Address the WebSocket server binds (loopback by default).
    pub host: String,
    /// Port (0 = any free port; the ready line says which).
    pub port: u16,
    /// Send every `decimate`-th state (1 = every state, the plant rate).
    pub decimate: u32,
}

/// Why the bridge stopped or could not start.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("plant '{plant_id}': {message}")]
    Plant { plant_id: String, message: String },
    #[error("Foxglove server on {host}:{port}: {message}")]
    Server { host: String, port: u16, message: String },
}

/// What the bridge did, for its closing line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeReport {
    pub states_received: u64,
    pub states_sent: u64,
    pub commands_seen: u64,
    pub statuses_seen: u64,
}

/// What the ready line reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeReady {
    pub host: String,
    pub port: u16,
    pub topics: Vec<String>,
}

struct Sink {
    spec: ChannelSpec,
    raw: Arc<foxglove::RawChannel>,
}

impl Sink {
    fn new(ctx: &Arc<foxglove::Context>, spec: &ChannelSpec) -> Result<Self, String> {
        let raw = foxglove::ChannelBuilder::new(&spec.topic)
            .context(ctx)
            .message_encoding(crate::channels::MESSAGE_ENCODING)
            .schema(foxglove::Schema::new(
                spec.schema_name,
                crate::channels::SCHEMA_ENCODING,
                spec.schema.clone().into_bytes(),
            ))
            .metadata(spec.metadata.clone())
            .build_raw()
            .map_err(|e| format!("channel {}: {e}", spec.topic))?;
        Ok(Self { spec: spec.clone(), raw })
    }

    fn log(&self, msg: &str, log_time: u64) {
        self.raw.log_with_meta(msg.as_bytes(), foxglove::PartialMetadata::with_log_time(log_time));
    }
}

/// The channels of the plant `info` describes, as the bridge serves them.
struct Served {
    channels: Channels,
    outputs: Vec<Sink>,
    command: Sink,
    flags: Sink,
    status: Sink,
    info: Sink,
    info_json: String,
    surfaces: usize,
}

impl Served {
    fn new(ctx: &Arc<foxglove::Context>, info: &Info) -> Result<Self, String> {
        let surfaces: Vec<String> = info.surfaces.iter().map(|s| s.name.clone()).collect();
        let channels = Channels::new(&info.plant_id, &surfaces, &info.outputs);
        let info_value = serde_json::to_value(info).map_err(|e| format!("Info: {e}"))?;
        let status_value = serde_json::to_value(sample_status(info)).map_err(|e| format!("Status: {e}"))?;
        Ok(Self {
            outputs: channels.output_specs().map(|s| Sink::new(ctx, s)).collect::<Result<_, _>>()?,
            command: Sink::new(ctx, channels.command_spec())?,
            flags: Sink::new(ctx, channels.flags_spec())?,
            status: Sink::new(ctx, &document_spec(Kind::Status, &info.plant_id, &status_value))?,
            info: Sink::new(ctx, &document_spec(Kind::Info, &info.plant_id, &info_value))?,
            info_json: info_value.to_string(),
            surfaces: surfaces.len(),
            channels,
        })
    }

    fn topics(&self) -> Vec<String> {
        self.outputs
            .iter()
            .chain([&self.command, &self.flags, &self.status, &self.info])
            .map(|s| s.spec.topic.clone())
            .collect()
    }

    fn close(&self) {
        for s in self.outputs.iter().chain([&self.command, &self.flags, &self.status, &self.info]) {
            s.raw.close();
        }
    }
}

/// A Status with every field present (the schema of the `status` channel is made from it).
fn sample_status(info: &Info) -> Status {
    Status {
        plant_id: info.plant_id.clone(),
        step_index: 0,
        sim_time_s: 0.5,
        mode: info.mode,
        paused: false,
        diverged: false,
        watchdog_active: false,
        counters: Counters::default(),
        timing: Timing::default(),
        unstable_modes: vec!["spiral".into()],
        transport: Some(aeroplant_proto::TransportStats::default()),
        flight: Some(aeroplant_proto::FlightStatus {
            v_m_s: 50.0,
            altitude_m: Some(0.0),
            rho_kg_m3: 1.225,
            mach: 0.15,
            q_pa: 1531.25,
            alpha0_rad: 0.03,
            theta0_rad: 0.03,
            trim_deflections_rad: vec![0.0],
            model_v_m_s: 50.0,
            model_rho_kg_m3: 1.225,
            mach_tables: "aero (Mach 0.15)".into(),
            least_damped_elastic: Some(aeroplant_proto::LeastDampedRoot {
                mode: "elastic:E01".into(),
                re: -1.0,
                im: 21.0,
                damping_ratio: 0.05,
                frequency_hz: 3.2,
            }),
            model_updates: 0,
            moving: false,
            held: Some(String::new()),
            last_update_s: 0.0,
        }),
    }
}

fn plant_err(plant_id: &str) -> impl Fn(aeroplant_proto::client::ClientError) -> BridgeError + '_ {
    move |e| BridgeError::Plant { plant_id: plant_id.to_string(), message: e.to_string() }
}

/// Runs the bridge until `stop` is set: connects to the plant, starts the server, calls
/// `on_ready`, then forwards until stopped.
pub fn run(
    settings: &BridgeSettings,
    stop: &AtomicBool,
    on_ready: impl FnOnce(&BridgeReady),
) -> Result<BridgeReport, BridgeError> {
    let id = settings.plant_id.as_str();
    let transport = ZenohTransport::open(id, &settings.zenoh).map_err(plant_err(id))?;
    let mut client = PlantClient::connect(transport, settings.zenoh.open_timeout).map_err(plant_err(id))?;
    let keys = PlantKeys::new(id).map_err(|e| BridgeError::Plant { plant_id: id.into(), message: e.to_string() })?;
    let zerr = |e: zenoh::Error| BridgeError::Plant { plant_id: id.into(), message: format!("zenoh: {e}") };
    let session = client.transport().session().clone();
    let status_sub = session.declare_subscriber(keys.status.clone()).with(RingChannel::new(16)).wait().map_err(zerr)?;
    let command_sub =
        session.declare_subscriber(keys.command.clone()).with(RingChannel::new(256)).wait().map_err(zerr)?;

    let server_err =
        |message: String| BridgeError::Server { host: settings.host.clone(), port: settings.port, message };
    let ctx = foxglove::Context::new();
    let mut served = Served::new(&ctx, client.info()).map_err(server_err)?;
    let server = foxglove::WebSocketServer::new()
        .name(format!("aeroplant {id}"))
        .bind(settings.host.clone(), settings.port)
        .capabilities([foxglove::websocket::Capability::Time])
        .context(&ctx)
        .start_blocking()
        .map_err(|e| server_err(e.to_string()))?;
    on_ready(&BridgeReady { host: settings.host.clone(), port: server.port(), topics: served.topics() });

    let mut report = BridgeReport::default();
    let mut timeline = Timeline::default();
    let mut last: Option<State> = None;
    let mut msg = String::with_capacity(4096);
    let mut last_info = Instant::now() - INFO_PERIOD;
    let mut last_time = Instant::now() - TIME_PERIOD;
    let decimate = u64::from(settings.decimate.max(1));
    while !stop.load(Ordering::Relaxed) {
        if let Some(s) = client.recv_state(Duration::from_millis(50)).map_err(plant_err(id))? {
            report.states_received += 1;
            if last.as_ref().is_some_and(|p| p.boot_id != s.boot_id) {
                // The plant restarted: its model may have changed.
                if let Ok(info) = client.refresh_info().cloned() {
                    served.close();
                    served = Served::new(&ctx, &info).map_err(server_err)?;
                }
                timeline = Timeline::default();
            }
            let new_epoch = last.as_ref().is_some_and(|p| p.boot_id == s.boot_id && p.epoch != s.epoch);
            let log_time = timeline.log_time(new_epoch, s.sim_time_ns);
            if report.states_received % decimate == 1 % decimate {
                report.states_sent += 1;
                for (k, sink) in served.outputs.iter().enumerate() {
                    if sink.raw.has_sinks() {
                        served.channels.output_message(k, s.epoch, s.step_index, s.sim_time_ns, &s.values, &mut msg);
                        sink.log(&msg, log_time);
                    }
                }
                if served.flags.raw.has_sinks() {
                    Channels::flags_message(s.epoch, s.step_index, s.sim_time_ns, s.flags, &mut msg);
                    served.flags.log(&msg, log_time);
                }
            }
            last = Some(s);
        }
        let now_ns = timeline.now();
        while let Ok(Some(sample)) = command_sub.handler().try_recv() {
            // A command that does not decode is the plant's to reject and count; not shown.
            if let Ok(c) = decode_command(&sample.payload().to_bytes()) {
                report.commands_seen += 1;
                if c.deflections_rad.len() == served.surfaces && served.command.raw.has_sinks() {
                    let (epoch, t) = last.as_ref().map_or((0, 0), |s| (s.epoch, s.sim_time_ns));
                    served.channels.command_message(epoch, c.step_index, t, c.seq, &c.deflections_rad, &mut msg);
                    served.command.log(&msg, now_ns);
                }
            }
        }
        while let Ok(Some(sample)) = status_sub.handler().try_recv() {
            let bytes = sample.payload().to_bytes();
            if decode_json::<Status>(&bytes).is_ok() {
                report.statuses_seen += 1;
                if let Ok(text) = std::str::from_utf8(&bytes) {
                    served.status.log(text, now_ns);
                }
            }
        }
        if last_info.elapsed() >= INFO_PERIOD {
            served.info.log(&served.info_json, now_ns);
            last_info = Instant::now();
        }
        if last_time.elapsed() >= TIME_PERIOD && last.is_some() {
            server.broadcast_time(now_ns);
            last_time = Instant::now();
        }
    }
    drop((status_sub, command_sub));
    server.stop().wait_blocking();
    Ok(report)
}
