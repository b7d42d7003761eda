//! iceoryx2 0.10 adapter of the plant (same host, shared memory).
//!
//! The plant creates (open-or-create, with its QoS) every service; controllers only open them:
//!
//! | service | pattern | settings |
//! |---|---|---|
//! | `aeroplant/<id>/state` | publish-subscribe `StateSample` | history 1, safe overflow, subscriber buffer 8, ≤ [`Iox2Settings::max_subscribers`] subscribers |
//! | `aeroplant/<id>/state` | event | the plant notifies after each sample |
//! | `aeroplant/<id>/command` | publish-subscribe `CommandSample` | history 1, safe overflow, buffer 8, ≤ [`Iox2Settings::max_controllers`] publishers |
//! | `aeroplant/<id>/command` | event | controllers notify after each sample; the plant's real-time thread listens (lockstep wakes on it); the plant's doorbell relay notifies it for zenoh commands and control requests |
//! | `aeroplant/<id>/{info,status,control}` | request-response `[u8]` → `[u8]` | JSON, see `aeroplant_proto::client` |
//!
//! Who runs where:
//!
//! * [`Iox2Commands`] / [`Iox2States`] are created **on the real-time thread** (iceoryx2 ports
//!   are used from the thread that made them) by [`create_rt`]. Publishing is `send_copy` +
//!   `notify` (non-blocking; safe overflow means a slow subscriber never blocks the plant; the
//!   one allocation per published state is iceoryx2's own, made by every loan of a sample, see
//!   `tests/plant_alloc.rs`);
//!   `poll_latest` drains the command subscriber without blocking, checks each sample
//!   (version, padding, length; stale samples from before this plant started are discarded),
//!   admits it through [`Wire::admit`] and keeps the newest. In lockstep the real-time thread
//!   blocks on the command event's listener (`wait_for_arrival`), so a command over shared
//!   memory wakes it directly; the doorbell's rings (zenoh commands, control requests) are
//!   relayed to the same event by a thread-safe notifier.
//! * [`Iox2Services`] runs the three request-response servers on their own thread and node
//!   (Control waits for the runtime; that must not happen on the real-time thread).
//!
//! Start-up cleans up dead nodes' resources and retries with backoff while iceoryx2 reports a
//! service as corrupted / being destroyed / in flux. Signal handling is disabled on every node:
//! the daemon owns SIGINT / SIGTERM. Dropping the halves and the service thread removes the
//! services (and their `/dev/shm` files) once no other process holds them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use aeroplant_proto::client::{iox_control, iox_info, iox_status};
use aeroplant_proto::{encode_json, CommandSample, StateSample};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::control::ControlBroker;
use super::{TransportError, Wire};
use crate::runtime::{CommandSource, IncomingCommand, OutgoingState, RuntimeStatus, StateSink};

/// iceoryx2 settings of the plant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Iox2Settings {
    /// iceoryx2 `global.prefix` (file prefix in /dev/shm and the iceoryx2 root path); `None` =
    /// the iceoryx2 default (`iox2_`). Controllers must use the same.
    pub prefix: Option<String>,
    /// Most state subscribers (controllers, monitors).
    pub max_subscribers: usize,
    /// Most command publishers.
    pub max_controllers: usize,
}

impl Iox2Settings {
    /// Nodes every plant-side service admits: subscribers and controllers, plus 4 for the
    /// plant's own nodes with headroom (the same bound on all five services).
    pub fn max_nodes(&self) -> usize {
        self.max_subscribers + self.max_controllers + 4
    }
}

impl Default for Iox2Settings {
    fn default() -> Self {
        use crate::defaults as d;
        Self { prefix: None, max_subscribers: d::IOX2_MAX_SUBSCRIBERS, max_controllers: d::IOX2_MAX_CONTROLLERS }
    }
}

fn ierr(what: &str, e: impl std::fmt::Debug) -> TransportError {
    TransportError::Iox2(format!("{what}: {e:?}"))
}

/// Errors iceoryx2 asks to retry (a concurrent cleanup or creation is in progress).
fn transient(e: &impl std::fmt::Debug) -> bool {
    let s = format!("{e:?}");
    [
        "ServiceInCorruptedState",
        "IsMarkedForDestruction",
        "SystemInFlux",
        "IsBeingCreatedByAnotherInstance",
        "HangsInCreation",
    ]
    .iter()
    .any(|k| s.contains(k))
}

/// Runs `f` until it succeeds, retrying transient failures with backoff for up to 5 s.
fn retry<T, E: std::fmt::Debug>(what: &str, mut f: impl FnMut() -> Result<T, E>) -> Result<T, TransportError> {
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut backoff = Duration::from_millis(2);
    loop {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) if transient(&e) && Instant::now() + backoff < deadline => {
                std::thread::sleep(backoff);
                backoff = (backoff * 2).min(Duration::from_millis(200));
            }
            Err(e) => return Err(ierr(what, e)),
        }
    }
}

fn node<S: iceoryx2::service::Service>(settings: &Iox2Settings, name: &str) -> Result<Node<S>, TransportError> {
    let cfg = aeroplant_proto::client::iox2_config(settings.prefix.as_deref()).map_err(|e| ierr("config", e))?;
    let name = NodeName::new(name).map_err(|e| ierr("node name", e))?;
    let node = retry("create node", || {
        NodeBuilder::new().name(&name).config(&cfg).signal_handling_mode(SignalHandlingMode::Disabled).create::<S>()
    })?;
    // Resources of crashed processes (dead nodes) would otherwise block or confuse the services.
    let _ = node.try_cleanup_dead_nodes();
    Ok(node)
}

fn service_name(s: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(s).map_err(|e| ierr("service name", e))
}

/// Real-time side, commands.
pub struct Iox2Commands {
    sub: Subscriber<ipc::Service, CommandSample, ()>,
    /// On the command event: the lockstep runtime blocks here (see [`CommandSource::wait_for_arrival`]).
    listener: Listener<ipc::Service>,
    wire: Arc<Wire>,
    /// Holding the command event service's factory keeps the service (and its QoS).
    _cmd_event: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    /// The doorbell's relay (see [`crate::runtime::Doorbell::set_relay`]): a ring from another
    /// source fires the command event, so `listener` is the one thing the runtime waits on.
    _relay: Arc<dyn Fn() + Send + Sync>,
}

/// The command event service with the plant's QoS (the real-time side creates it, the relay
/// opens the same one). Notifiers: the controllers plus the relay.
fn command_event_service<S: iceoryx2::service::Service>(
    node: &Node<S>,
    settings: &Iox2Settings,
    name: &ServiceName,
    what: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, TransportError> {
    retry(what, || {
        node.service_builder(name)
            .event()
            .max_notifiers(settings.max_controllers + 1)
            .max_listeners(4)
            .max_nodes(settings.max_nodes())
            .open_or_create()
    })
}

/// The doorbell relay: its own thread-safe node (same shared-memory layout as `ipc`; only the
/// in-process locking differs, so its ports may be used from any thread) with a notifier on the
/// command event. Zenoh's subscriber callback and the control broker ring the doorbell from
/// their threads; through the relay that wakes the real-time thread's listener directly.
fn doorbell_relay(settings: &Iox2Settings, wire: &Wire) -> Result<Arc<dyn Fn() + Send + Sync>, TransportError> {
    let node = node::<ipc_threadsafe::Service>(settings, &format!("aeroplant-relay-{}", wire.keys.id))?;
    let name = service_name(&wire.keys.iox_command_event)?;
    let ev = command_event_service(&node, settings, &name, "command event service (relay)")?;
    let notifier = ev.notifier_builder().create().map_err(|e| ierr("relay notifier", e))?;
    Ok(Arc::new(move || {
        let _keep = (&node, &ev);
        let _ = notifier.notify();
    }))
}

/// Real-time side, states.
pub struct Iox2States {
    publisher: Publisher<ipc::Service, StateSample, ()>,
    notifier: Notifier<ipc::Service>,
    scratch: Box<StateSample>,
    wire: Arc<Wire>,
    _node: Node<ipc::Service>,
}

/// Creates the plant's publish-subscribe and event services and its ports. Call it on the
/// thread that will run the runtime.
pub fn create_rt(settings: &Iox2Settings, wire: Arc<Wire>) -> Result<(Iox2Commands, Iox2States), TransportError> {
    let node = node(settings, &format!("aeroplant-plant-{}", wire.keys.id))?;
    let keys = &wire.keys;
    let state_name = service_name(&keys.iox_state)?;
    let state_svc = retry("state service", || {
        node.service_builder(&state_name)
            .publish_subscribe::<StateSample>()
            .max_publishers(2)
            .max_subscribers(settings.max_subscribers)
            .max_nodes(settings.max_nodes())
            .history_size(1)
            .subscriber_max_buffer_size(8)
            .enable_safe_overflow(true)
            .open_or_create()
    })?;
    let state_ev_name = service_name(&keys.iox_state_event)?;
    let state_ev = retry("state event service", || {
        node.service_builder(&state_ev_name)
            .event()
            .max_notifiers(2)
            .max_listeners(settings.max_subscribers)
            .max_nodes(settings.max_nodes())
            .open_or_create()
    })?;
    let cmd_name = service_name(&keys.iox_command)?;
    let cmd_svc = retry("command service", || {
        node.service_builder(&cmd_name)
            .publish_subscribe::<CommandSample>()
            .max_publishers(settings.max_controllers)
            .max_subscribers(4)
            .max_nodes(settings.max_nodes())
            .history_size(1)
            .subscriber_max_buffer_size(8)
            .enable_safe_overflow(true)
            .open_or_create()
    })?;
    let cmd_ev_name = service_name(&keys.iox_command_event)?;
    let cmd_ev = command_event_service(&node, settings, &cmd_ev_name, "command event service")?;
    let publisher = state_svc.publisher_builder().create().map_err(|e| ierr("state publisher", e))?;
    let notifier = state_ev.notifier_builder().create().map_err(|e| ierr("state notifier", e))?;
    let sub = cmd_svc.subscriber_builder().buffer_size(8).create().map_err(|e| ierr("command subscriber", e))?;
    // The plant creates the command event service so that its QoS wins; the real-time thread
    // listens on it, and the doorbell relays other sources' rings to it.
    let listener = cmd_ev.listener_builder().create().map_err(|e| ierr("command listener", e))?;
    let relay = doorbell_relay(settings, &wire)?;
    wire.doorbell.set_relay(&relay);
    let commands = Iox2Commands { sub, listener, wire: wire.clone(), _cmd_event: cmd_ev, _relay: relay };
    let states = Iox2States { publisher, notifier, scratch: Box::new(StateSample::empty()), wire, _node: node };
    Ok((commands, states))
}

impl CommandSource for Iox2Commands {
    fn poll_latest(&mut self) -> Option<IncomingCommand> {
        let mut newest = None;
        let c = &self.wire.counters;
        // Bounded: at most the buffer size plus history per poll in practice.
        for _ in 0..64 {
            let s = match self.sub.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(_) => {
                    c.rejected_decode.fetch_add(1, Ordering::Relaxed);
                    break;
                }
            };
            let d = match s.deflections() {
                Ok(d) => d,
                Err(e) => {
                    c.count_proto_error(&e);
                    continue;
                }
            };
            c.iox2_commands.fetch_add(1, Ordering::Relaxed);
            if s.t_send_ns != 0 && s.t_send_ns < self.wire.start_ns {
                // Delivered from a publisher's history, sent before this plant started.
                c.count_rejection(crate::runtime::Rejection::Stale);
                continue;
            }
            if let Ok(ic) = self.wire.admit(s.step_index, s.seq, s.t_send_ns, d) {
                newest = Some(ic);
            }
        }
        newest
    }

    /// Blocks on the command event (a controller's notify after its sample, or a relayed ring)
    /// for at most `timeout_ns`, then drains the pending events.
    fn wait_for_arrival(&mut self, timeout_ns: u64) -> bool {
        self.listener.timed_wait(|_| {}, Duration::from_nanos(timeout_ns)).is_ok()
    }
}

impl StateSink for Iox2States {
    fn publish(&mut self, s: &OutgoingState) {
        self.wire.note_published(s);
        self.wire.to_sample(s, &mut self.scratch);
        let ok = self.publisher.send_copy(*self.scratch).is_ok() && self.notifier.notify().is_ok();
        if !ok {
            self.wire.counters.iox2_send_errors.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn publish_status(&mut self, s: &RuntimeStatus) {
        self.wire.store_status(s);
    }
}

type RrServer = Server<ipc::Service, [u8], (), [u8], ()>;

/// The Info / Status / Control request-response servers, on their own thread.
pub struct Iox2Services {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Iox2Services {
    /// Creates the services on a new thread and waits until they exist (or failed).
    pub fn start(settings: &Iox2Settings, wire: Arc<Wire>, broker: Arc<ControlBroker>) -> Result<Self, TransportError> {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel::<Result<(), TransportError>>();
        let (st, settings) = (stop.clone(), settings.clone());
        let thread = std::thread::Builder::new()
            .name("aeroplant-iox2srv".into())
            .spawn(move || {
                let servers = match make_servers(&settings, &wire) {
                    Ok(s) => {
                        let _ = tx.send(Ok(()));
                        s
                    }
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        return;
                    }
                };
                serve(&servers, &wire, &broker, &st);
            })
            .map_err(|e| TransportError::Setup(format!("iceoryx2 service thread: {e}")))?;
        match rx.recv() {
            Ok(Ok(())) => Ok(Self { stop, thread: Some(thread) }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => Err(TransportError::Iox2("service thread ended during start-up".into())),
        }
    }

    /// Stops the thread and drops the services.
    pub fn shutdown(mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Iox2Services {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Servers {
    info: RrServer,
    status: RrServer,
    control: RrServer,
    _node: Node<ipc::Service>,
}

fn make_servers(settings: &Iox2Settings, wire: &Wire) -> Result<Servers, TransportError> {
    let node = node(settings, &format!("aeroplant-srv-{}", wire.keys.id))?;
    let mk = |name: String| -> Result<RrServer, TransportError> {
        let sn = service_name(&name)?;
        let svc = retry("request-response service", || {
            node.service_builder(&sn)
                .request_response::<[u8], [u8]>()
                .max_servers(1)
                .max_clients(settings.max_subscribers)
                .max_nodes(settings.max_nodes())
                .open_or_create()
        })?;
        svc.server_builder()
            .initial_max_slice_len(16 * 1024)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| ierr("request-response server", e))
    };
    let id = &wire.keys.id;
    Ok(Servers { info: mk(iox_info(id))?, status: mk(iox_status(id))?, control: mk(iox_control(id))?, _node: node })
}

fn respond(server: &RrServer, mut f: impl FnMut(&[u8]) -> Vec<u8>) -> bool {
    let mut any = false;
    while let Ok(Some(req)) = server.receive() {
        any = true;
        let body = f(req.payload());
        if let Ok(r) = req.loan_slice_uninit(body.len()) {
            let _ = r.write_from_slice(&body).send();
        }
    }
    any
}

fn serve(s: &Servers, wire: &Wire, broker: &ControlBroker, stop: &AtomicBool) {
    let unknown = br#"{"ok":false,"reason":"no status yet"}"#;
    while !stop.load(Ordering::Acquire) {
        let mut any = respond(&s.info, |_| wire.info_json.clone());
        any |= respond(&s.status, |_| wire.status_json().unwrap_or_else(|| unknown.to_vec()));
        any |= respond(&s.control, |req| {
            encode_json(&broker.handle_json(req)).unwrap_or_else(|_| b"{\"ok\":false,\"reason\":\"encode\"}".to_vec())
        });
        if !any {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
