//! zenoh 1.10 adapter of the plant (keys `aeroplant/<id>/...` from `aeroplant_proto::keys`).
//!
//! Threads and who owns what:
//!
//! * Real-time thread: [`ZenohCommands`] ([`CommandSource`]) takes the newest admitted command
//!   from a slot with `try_lock`. [`ZenohStates`] ([`StateSink`]), free-running and batch:
//!   pushes each state into a wait-free rtrb ring and unparks the I/O thread, so the real-time
//!   thread never waits for zenoh (a `put` may block up to `wait_before_drop` = 1 ms even with
//!   `CongestionControl::Drop`). **Lockstep**: encodes and `put`s the state itself. A lockstep
//!   plant has no wall-clock deadline (its next step cannot start before the controller has
//!   answered this state), so the hand-off to the I/O thread bought nothing and cost one more
//!   thread wake-up per step on the command → state path (`docs/lockstep.md` has the
//!   `bench_transport` numbers before and after).
//! * I/O thread (`aeroplant-zenoh`): drains the ring, encodes, `put`s on the `state` publisher
//!   (express, `Priority::RealTime`, `CongestionControl::Drop`), and publishes the Status JSON
//!   every `status_period`.
//! * zenoh's RX threads run the callbacks: `command` subscriber (decode → count errors → admit
//!   → slot; latest wins, never a FIFO handler), `info` queryable (precomputed JSON).
//! * Control worker (`aeroplant-zctl`): the `control` queryable's callback only forwards the
//!   query; the worker decodes it, waits for the runtime (bounded by the broker's timeout) and
//!   replies, so zenoh's RX thread is never held.
//! * The `alive` liveliness token lives as long as the session.
//!
//! Defaults are hermetic: peer mode, listen `tcp/127.0.0.1:7447`, multicast and gossip scouting
//! off. Anything wider needs explicit endpoints or a zenoh config file.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

use aeroplant_proto::keys::STATE_SCHEMA;
use aeroplant_proto::{decode_command, encode_json, encode_state, State, MAX_COMMAND_LEN};
use rtrb::{Consumer, Producer, RingBuffer};
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Queryable};
use zenoh::{Session, Wait};

use super::control::ControlBroker;
use super::{TransportError, Wire};
use crate::config::{ZenohMode, ZenohSettings};
use crate::runtime::{CommandSource, IncomingCommand, OutgoingState, RuntimeStatus, StateSink};

/// Default listen endpoint when none is configured (peer / router mode).
pub use crate::defaults::ZENOH_LISTEN as DEFAULT_LISTEN;

fn zerr(e: impl std::fmt::Display) -> TransportError {
    TransportError::Zenoh(e.to_string())
}

/// The zenoh config of the plant: `settings` (listen defaults to [`DEFAULT_LISTEN`] unless in
/// client mode or a config file gives its own), hermetic unless `settings.config_file` is set.
pub fn plant_config(settings: &ZenohSettings) -> Result<zenoh::Config, TransportError> {
    let listen = listen_endpoints(settings);
    let mut c = aeroplant_proto::client::hermetic_config(
        settings.mode.as_str(),
        &listen,
        &settings.connect,
        settings.config_file.as_deref(),
    )
    .map_err(|e| TransportError::Zenoh(e.to_string()))?;
    if settings.mode == ZenohMode::Client {
        // A client whose router is not up yet fails at once by default; give it a few seconds.
        let _ = c.insert_json5("connect/timeout_ms", "5000");
    }
    Ok(c)
}

/// The endpoints the plant listens on: the configured ones, or [`DEFAULT_LISTEN`] (peer and
/// router mode without a config file).
pub fn listen_endpoints(settings: &ZenohSettings) -> Vec<String> {
    let mut listen = settings.listen.clone();
    if listen.is_empty() && settings.config_file.is_none() && settings.mode != ZenohMode::Client {
        listen.push(DEFAULT_LISTEN.to_string());
    }
    listen
}

/// Latest-wins command slot shared by the subscriber callback and the real-time thread.
#[derive(Default)]
struct CommandSlot(Mutex<Option<IncomingCommand>>);

/// Real-time side, commands: the newest admitted command (non-blocking).
pub struct ZenohCommands {
    slot: Arc<CommandSlot>,
}

impl CommandSource for ZenohCommands {
    fn poll_latest(&mut self) -> Option<IncomingCommand> {
        // try_lock: if the callback is writing right now, the command is picked up next poll.
        self.slot.0.try_lock().ok()?.take()
    }
}

/// Real-time side, states: hands states to the I/O thread (wait-free; dropped and counted if
/// the ring is full).
pub struct ZenohStates {
    tx: Producer<OutgoingState>,
    io: Thread,
    wire: Arc<Wire>,
    /// A zenoh subscriber matches the state key (see `start`).
    matching: Arc<AtomicBool>,
    /// Lockstep: the `state` publisher, put from this thread (see the module doc).
    direct: Option<Arc<StatePublisher>>,
    /// Lockstep: the protocol State reused for every encode.
    st: State,
}

type StatePublisher = zenoh::pubsub::Publisher<'static>;

/// A protocol State whose values never reallocate (reused for every encode).
fn state_buffer() -> State {
    State { values: Vec::with_capacity(aeroplant_proto::MAX_VALUES), ..State::default() }
}

fn put_state(wire: &Wire, publisher: &StatePublisher, p: &OutgoingState, st: &mut State) {
    wire.to_state(p, st);
    if let Ok(b) = encode_state(st) {
        let _ = publisher.put(ZBytes::from(b)).wait();
    }
}

impl StateSink for ZenohStates {
    fn publish(&mut self, s: &OutgoingState) {
        self.wire.note_published(s);
        if !self.matching.load(Ordering::Acquire) {
            return;
        }
        if let Some(p) = &self.direct {
            put_state(&self.wire, p, s, &mut self.st);
            return;
        }
        if self.tx.push(*s).is_err() {
            self.wire.counters.states_dropped.fetch_add(1, Ordering::Relaxed);
        }
        self.io.unpark();
    }

    fn publish_status(&mut self, s: &RuntimeStatus) {
        self.wire.store_status(s);
    }
}

/// Owns the session and the threads; [`ZenohHandle::shutdown`] tears them down in bounded time.
pub struct ZenohHandle {
    stop: Arc<AtomicBool>,
    io: Option<JoinHandle<()>>,
    io_thread: Thread,
    parts: Option<Parts>,
    /// The endpoints the session listens on (as configured).
    pub listen: Vec<String>,
}

struct Parts {
    session: Session,
    token: LivelinessToken,
    command_sub: Subscriber<()>,
    info_q: Queryable<()>,
    control_q: Queryable<()>,
}

/// Opens the session and declares everything. Returns the two real-time halves and the handle.
pub fn start(
    settings: &ZenohSettings,
    wire: Arc<Wire>,
    broker: Arc<ControlBroker>,
    status_period: Duration,
) -> Result<(ZenohCommands, ZenohStates, ZenohHandle), TransportError> {
    let config = plant_config(settings)?;
    let listen = listen_endpoints(settings);
    let session = zenoh::open(config).wait().map_err(zerr)?;
    let keys = wire.keys.clone();

    let state_pub: Arc<StatePublisher> = Arc::new(
        session
            .declare_publisher(keys.state.clone())
            .encoding(Encoding::APPLICATION_OCTET_STREAM.with_schema(STATE_SCHEMA))
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(zerr)?,
    );
    // Whether any subscriber matches the state key: without one the real-time side neither
    // queues the state nor wakes the I/O thread (on a small machine that wake competes with the
    // co-located iceoryx2 controller for a core). Set by zenoh's matching listener, initialised
    // from the current status after the listener exists (so no change is missed).
    let matching = Arc::new(AtomicBool::new(false));
    let m2 = matching.clone();
    state_pub
        .matching_listener()
        .callback(move |st| m2.store(st.matching(), Ordering::Release))
        .background()
        .wait()
        .map_err(zerr)?;
    if state_pub.matching_status().wait().map_err(zerr)?.matching() {
        matching.store(true, Ordering::Release);
    }
    let status_pub = session
        .declare_publisher(keys.status.clone())
        .encoding(Encoding::APPLICATION_JSON)
        .congestion_control(CongestionControl::Drop)
        .wait()
        .map_err(zerr)?;

    let slot = Arc::new(CommandSlot::default());
    let (cw, cs) = (wire.clone(), slot.clone());
    let command_sub = session
        .declare_subscriber(keys.command.clone())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            if bytes.len() > MAX_COMMAND_LEN {
                cw.counters.oversized.fetch_add(1, Ordering::Relaxed);
            }
            match decode_command(&bytes) {
                Ok(c) => {
                    cw.counters.zenoh_commands.fetch_add(1, Ordering::Relaxed);
                    if let Ok(ic) = cw.admit(c.step_index, c.seq, c.t_send_ns, &c.deflections_rad) {
                        if let Ok(mut g) = cs.0.lock() {
                            *g = Some(ic);
                        }
                        cw.doorbell.ring();
                    }
                }
                Err(e) => cw.counters.count_proto_error(&e),
            }
        })
        .wait()
        .map_err(zerr)?;

    let info_json = wire.info_json.clone();
    let info_key = keys.info.clone();
    let info_q = session
        .declare_queryable(keys.info.clone())
        .callback(move |q| {
            let _ =
                q.reply(info_key.clone(), ZBytes::from(info_json.clone())).encoding(Encoding::APPLICATION_JSON).wait();
        })
        .wait()
        .map_err(zerr)?;

    let (qtx, qrx) = mpsc::channel::<Query>();
    let control_q = session
        .declare_queryable(keys.control.clone())
        .callback(move |q| {
            let _ = qtx.send(q);
        })
        .wait()
        .map_err(zerr)?;
    let control_key = keys.control.clone();
    std::thread::Builder::new()
        .name("aeroplant-zctl".into())
        .spawn(move || {
            // Ends when the queryable (and with it the sender) is dropped.
            while let Ok(q) = qrx.recv() {
                let reply = match q.payload() {
                    Some(p) => broker.handle_json(&p.to_bytes()),
                    None => broker.refuse("control query without a payload: send Control JSON"),
                };
                let bytes = encode_json(&reply).unwrap_or_else(|_| b"{\"ok\":false,\"reason\":\"encode\"}".to_vec());
                let _ = q.reply(control_key.clone(), ZBytes::from(bytes)).encoding(Encoding::APPLICATION_JSON).wait();
            }
        })
        .map_err(|e| TransportError::Setup(format!("control worker thread: {e}")))?;

    let token = session.liveliness().declare_token(keys.alive.clone()).wait().map_err(zerr)?;

    let (tx, rx) = RingBuffer::<OutgoingState>::new(256);
    let stop = Arc::new(AtomicBool::new(false));
    let (st, iw, sp) = (stop.clone(), wire.clone(), state_pub.clone());
    let io = std::thread::Builder::new()
        .name("aeroplant-zenoh".into())
        .spawn(move || io_loop(rx, sp, status_pub, iw, st, status_period))
        .map_err(|e| TransportError::Setup(format!("zenoh I/O thread: {e}")))?;
    let io_thread = io.thread().clone();
    let direct = (wire.mode == crate::runtime::Mode::Lockstep).then_some(state_pub);
    let st = state_buffer();
    let states = ZenohStates { tx, io: io_thread.clone(), wire, matching, direct, st };
    let handle = ZenohHandle {
        stop,
        io: Some(io),
        io_thread,
        parts: Some(Parts { session, token, command_sub, info_q, control_q }),
        listen,
    };
    Ok((ZenohCommands { slot }, states, handle))
}

fn io_loop(
    mut rx: Consumer<OutgoingState>,
    state_pub: Arc<StatePublisher>,
    status_pub: zenoh::pubsub::Publisher<'static>,
    wire: Arc<Wire>,
    stop: Arc<AtomicBool>,
    status_period: Duration,
) {
    let mut st = state_buffer();
    let mut next_status = Instant::now();
    loop {
        let stopping = stop.load(Ordering::Acquire);
        while let Ok(p) = rx.pop() {
            put_state(&wire, &state_pub, &p, &mut st);
        }
        let now = Instant::now();
        if now >= next_status || stopping {
            if let Some(j) = wire.status_json() {
                let _ = status_pub.put(ZBytes::from(j)).wait();
            }
            next_status = now + status_period;
        }
        if stopping {
            break;
        }
        std::thread::park_timeout(next_status.saturating_duration_since(Instant::now()).min(Duration::from_millis(20)));
    }
}

impl ZenohHandle {
    /// Stops the I/O thread (after it drained the ring and published a last status), drops the
    /// liveliness token, undeclares and closes the session. Waits at most `timeout` for zenoh;
    /// returns false if the close did not finish in time (then it finishes in the background).
    pub fn shutdown(mut self, timeout: Duration) -> bool {
        self.stop.store(true, Ordering::Release);
        self.io_thread.unpark();
        if let Some(io) = self.io.take() {
            let _ = io.join();
        }
        let Some(p) = self.parts.take() else { return true };
        let (tx, rx) = mpsc::channel();
        let spawned = std::thread::Builder::new().name("aeroplant-zclose".into()).spawn(move || {
            let Parts { session, token, command_sub, info_q, control_q } = p;
            let _ = token.undeclare().wait();
            let _ = command_sub.undeclare().wait();
            let _ = info_q.undeclare().wait();
            let _ = control_q.undeclare().wait();
            let _ = session.close().wait();
            let _ = tx.send(());
        });
        spawned.is_ok() && rx.recv_timeout(timeout).is_ok()
    }
}

impl Drop for ZenohHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        self.io_thread.unpark();
    }
}
