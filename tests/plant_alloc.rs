//! Proves the hot paths allocate nothing: a counting global allocator that counts only on the
//! thread (and during the window) being measured.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::AtomicBool;

use aeroplant::plant::batch::BatchPlant;
use aeroplant::plant::kernels::KernelKind;
use aeroplant::plant::synthetic::synthetic_aircraft;
use aeroplant::plant::{ActuatorDynamics, ActuatorSpec, DiscretePlant, PlantOptions, StepOutcome};
use aeroplant::runtime::io::{loopback, NoControl};
use aeroplant::runtime::record::{start_recorder, RecordLayout, RecorderSettings};
use aeroplant::runtime::{
    CommandSource, ControlOp, ControlRequest, FixedStr, IncomingCommand, Io, MockClock, Mode, OutgoingState,
    RealtimeSettings, Runtime, RuntimeSettings, StateSink,
};

struct Counting;

thread_local! {
    static TRACK: Cell<bool> = const { Cell::new(false) };
    /// Per thread: tests run in parallel, and another test's tracked section must not count here.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn note_alloc() {
    if TRACK.with(|t| t.get()) {
        ALLOCS.with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note_alloc();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note_alloc();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn count<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let before = ALLOCS.with(|a| a.get());
    TRACK.with(|t| t.set(true));
    let r = f();
    TRACK.with(|t| t.set(false));
    (ALLOCS.with(|a| a.get()) - before, r)
}

fn plant() -> DiscretePlant {
    let syn = synthetic_aircraft(6, 4, &["elevator", "aileron", "rudder"], 42);
    let specs = [
        ActuatorSpec::default(),
        ActuatorSpec { dynamics: ActuatorDynamics::second_order(25.0, 0.7), ..Default::default() },
        ActuatorSpec::default(),
    ];
    DiscretePlant::new(&syn.model, &specs, PlantOptions::new(1e-3)).unwrap()
}

#[test]
fn counter_sees_allocations() {
    let (n, v) = count(|| vec![1u8; 10]);
    assert!(n >= 1);
    drop(v);
}

#[test]
fn plant_step_reset_and_ic_do_not_allocate() {
    // every kernel this CPU runs (the dispatched one is the default; baseline is forced)
    for kind in KernelKind::ALL.into_iter().filter(|k| k.available()) {
        plant_hot_path_does_not_allocate(kind);
    }
}

fn plant_hot_path_does_not_allocate(kind: KernelKind) {
    let mut p = plant();
    p.set_kernel(kind).unwrap();
    let mut y = vec![0.0; p.n_outputs()];
    let (n, _) = count(|| {
        for k in 0..20_000u64 {
            let u = [0.05 * ((k / 500) % 2) as f64, 0.3, -0.01];
            p.step(&u, &mut y);
        }
        p.set_state_by_output_name("theta", 0.05).unwrap();
        let _ = p.set_state_by_output_name("no-such-output", 1.0);
        p.reset_to_trim();
        p.step(&[f64::NAN, 0.0, 0.0], &mut y);
    });
    assert_eq!(n, 0, "plant hot path ({kind:?} kernel) allocated {n} times");
}

#[test]
fn batch_plant_step_does_not_allocate() {
    for kind in KernelKind::ALL.into_iter().filter(|k| k.available()) {
        let mut p = plant();
        p.set_kernel(kind).unwrap();
        let k = 7;
        let mut b = BatchPlant::new(&p, k);
        let (nc, ny) = (p.n_inputs(), p.n_outputs());
        let mut u = vec![0.0; nc * k];
        let mut y = vec![0.0; ny * k];
        let mut out = vec![StepOutcome::Ok; k];
        let (n, _) = count(|| {
            for s in 0..5_000u64 {
                for (i, v) in u.iter_mut().enumerate() {
                    *v = 0.01 * ((s / 500 + i as u64) % 3) as f64;
                }
                // a campaign's slots: one parked, then given another run; the last one parked
                // (the products stop short of it)
                match s {
                    1000 => b.park(2),
                    2000 => b.load(2, &p),
                    3000 => b.park(k - 1),
                    _ => {}
                }
                b.step(&u, &[], &mut y, &mut out);
            }
            u[0] = f64::NAN;
            b.step(&u, &[], &mut y, &mut out);
        });
        assert_eq!(n, 0, "batch step ({kind:?} kernel) allocated {n} times");
    }
}

/// Lockstep controller in the same thread: answers every published state with the command for
/// the step it is waiting for.
struct EchoController {
    next: std::rc::Rc<Cell<Option<u64>>>,
    seq: u64,
}

impl CommandSource for EchoController {
    fn poll_latest(&mut self) -> Option<IncomingCommand> {
        let k = self.next.take()?;
        self.seq += 1;
        Some(IncomingCommand::new(k, self.seq, 0, &[0.01 * (k % 3) as f64, -0.02, 0.0]))
    }
}

struct NoteSink {
    next: std::rc::Rc<Cell<Option<u64>>>,
    last: OutgoingState,
}

impl StateSink for NoteSink {
    fn publish(&mut self, s: &OutgoingState) {
        self.next.set(Some(s.step_index));
        self.last = *s;
    }
}

#[test]
fn runtime_loops_do_not_allocate() {
    for mode in [Mode::Batch, Mode::FreeRunning, Mode::Lockstep] {
        let p = plant();
        let dir = std::env::temp_dir().join(format!("aeroplant-alloc-{}-{:?}", std::process::id(), mode));
        std::fs::create_dir_all(&dir).unwrap();
        let layout = RecordLayout::from_plant(&p, "alloc");
        let rs = RecorderSettings { csv: Some(dir.join("r.csv")), mcap: Some(dir.join("r.mcap")), ring_rows: 1 << 14 };
        let (prod, handle) = start_recorder(&rs, &layout).unwrap();
        // The real-time setup (SCHED_FIFO by default) runs once before the loop and reports what
        // it applied in strings; the loop is what must not allocate, so it is off here.
        let settings =
            RuntimeSettings { mode, status_every: 100, realtime: RealtimeSettings::OFF, ..Default::default() };
        let clock = MockClock::new(1_000_000);
        let mut rt = Runtime::new(p, settings, clock).unwrap();
        rt.attach_recorder(prod);
        let next = std::rc::Rc::new(Cell::new(None));
        let (mut ctx, mut crx) = loopback::commands(16);
        let (mut stx, mut srx) = loopback::states(4096);
        let (mut cli, mut srv) = loopback::control(8);
        let mut echo = EchoController { next: next.clone(), seq: 0 };
        let mut note = NoteSink { next, last: OutgoingState::default() };
        // Controls queued before the run: handled inside the loop.
        cli.request(ControlRequest {
            id: 1,
            op: ControlOp::SetInitialCondition { name: FixedStr::from_str("nope"), value: 1.0 },
        });
        cli.request(ControlRequest {
            id: 2,
            op: ControlOp::SetInitialCondition { name: FixedStr::from_str("theta"), value: 0.01 },
        });
        for k in 0..8 {
            ctx.send(IncomingCommand::new(k, k + 1, 0, &[0.01, 0.0, f64::NAN]));
        }
        let stop = AtomicBool::new(false);
        let (n, rep) = count(|| {
            let mut io = match mode {
                Mode::Lockstep => Io { commands: &mut echo, states: &mut note, control: &mut srv },
                _ => Io { commands: &mut crx, states: &mut stx, control: &mut srv },
            };
            rt.run(&mut io, &stop, Some(3000))
        });
        assert_eq!(n, 0, "{mode:?} loop allocated {n} times");
        assert_eq!(rep.status.controls_refused, 1);
        assert!(rep.status.step_index >= 2999, "{mode:?}: {}", rep.status.step_index);
        while srx.recv().is_some() {}
        assert!(cli.reply().is_some());
        let _ = NoControl;
        drop(rt);
        let sum = handle.finish().unwrap();
        assert_eq!(sum.rows_written + sum.rows_dropped, rep.status.step_index);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn disturbance_steps_do_not_allocate() {
    use aeroplant::disturbance::{
        Disturbances, GustAxis, OneMinusCosine, Turbulence, TurbulenceLevel, TurbulenceModel, TurbulenceSpec,
    };
    for model in [TurbulenceModel::Dryden, TurbulenceModel::VonKarman] {
        let spec = TurbulenceSpec::from_altitude(model, TurbulenceLevel::Moderate, 300.0, 50.0, 7).unwrap();
        let mut d = Disturbances::new(50.0, Some(Turbulence::new(spec, 0.001).unwrap())).unwrap();
        let gust = OneMinusCosine::new(GustAxis::Vertical, 30.0, 5.0, 0.5).unwrap();
        let (n, sum) = count(|| {
            let mut sum = 0.0;
            d.schedule_gust(gust).unwrap();
            for k in 0..10_000 {
                sum += d.step(k as f64 * 1e-3).w_m_s;
            }
            if let Some(t) = d.turbulence_mut() {
                t.reset(8);
            }
            sum
        });
        assert_eq!(n, 0, "{model:?}: turbulence + gust steps allocated {n} times");
        assert!(sum.is_finite());
    }
}

/// A plant with a gust input (the synthetic model with a `w_gust` channel that acts like its
/// elevator), flown through turbulence and a 1 − cos gust: sampling the gust input, stepping,
/// resetting and scheduling a gust allocate nothing.
#[test]
fn gust_input_and_plant_steps_do_not_allocate() {
    use aeroplant::disturbance::{
        Disturbances, GustAxis, OneMinusCosine, Turbulence, TurbulenceLevel, TurbulenceModel, TurbulenceSpec,
    };
    use aeroplant::plant::GustInput;
    let syn = synthetic_aircraft(6, 4, &["elevator", "aileron"], 42);
    let mut m = syn.model.clone();
    let (n, nc) = (m.a.nrows(), m.surfaces.len());
    let nch = nc + 1;
    let mut b = nalgebra::DMatrix::zeros(n, 3 * nch);
    for q in 0..3 {
        for j in 0..nc {
            b.set_column(q * nch + j, &m.b.column(q * nc + j));
        }
        if q < 2 {
            b.set_column(q * nch + nc, &m.b.column(q * nc));
        }
    }
    m.b = b;
    m.d = nalgebra::DMatrix::zeros(m.c.nrows(), 3 * nch);
    m.gusts = vec!["w_gust".into()];
    m.inputs = (0..3 * nch).map(|i| aeroplant::statespace::Signal::new(format!("u{i}"), "1")).collect();
    let mut p = DiscretePlant::new(&m, &[ActuatorSpec::default(); 2], PlantOptions::new(1e-3)).unwrap();
    let mut spec =
        TurbulenceSpec::from_altitude(TurbulenceModel::Dryden, TurbulenceLevel::Moderate, 300.0, 50.0, 7).unwrap();
    spec.axes.v = false;
    let d = Disturbances::new(50.0, Some(Turbulence::new(spec, 1e-3).unwrap())).unwrap();
    let mut g = GustInput::new(d, p.gusts(), 1e-3).unwrap();
    let gust = OneMinusCosine::new(GustAxis::Vertical, 30.0, 5.0, 0.5).unwrap();
    let u = vec![0.0; nc];
    let mut y = vec![0.0; p.n_outputs()];
    let (count_n, sum) = count(|| {
        g.schedule(gust).unwrap();
        let mut sum = 0.0;
        for k in 0..5_000u64 {
            let r = g.rates((k + 1) as f64 * 1e-3);
            p.step_with_gust(&u, r, &mut y);
            sum += y[0];
        }
        p.reset_to_trim();
        g.reset();
        p.set_gust_angles(g.initial_angles());
        sum
    });
    assert_eq!(count_n, 0, "gust input + plant steps allocated {count_n} times");
    assert!(sum.is_finite() && sum != 0.0);
}

/// The state sink under test (the command sources of both transports are polled in every run).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sink {
    Zenoh,
    Iceoryx2,
}

/// Outcome of one run of the runtime loop through the real transports' adapters.
struct RealRun {
    allocations: u64,
    steps: u64,
    zenoh_states_received: u64,
    /// States an iceoryx2 subscriber of the plant held after the measured run (its buffer
    /// keeps the newest few; 0 when the sink under test is zenoh's).
    iox2_states_received: u64,
}

/// The runtime loop on this thread with the daemon's real state sinks and command sources
/// (zenoh and iceoryx2, the adapters `aeroplant run` gives its real-time thread), a zenoh
/// subscriber in this process so the zenoh sink has a match and really publishes, an iceoryx2
/// observer (state subscriber and state-event listener) so the iceoryx2 sink delivers each
/// sample and its notification to a connected port, and, in lockstep, an in-process controller
/// answering each state. Only this thread's allocations count
/// (the transports' own threads and the subscriber's callbacks run elsewhere).
fn run_through_real_transports(mode: Mode, sink: Sink, port: u16) -> RealRun {
    use aeroplant::config::{ZenohMode, ZenohSettings};
    use aeroplant::transport::{control, iox2, zenoh as zt, Fanout, Wire};
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;
    use zenoh::Wait;

    let tag = format!("alloc{}{:?}{:?}", std::process::id(), mode, sink).to_lowercase();
    let p = plant();
    let keys = aeroplant_proto::keys::PlantKeys::new(&tag).unwrap();
    let wire = Arc::new(Wire::new(keys.clone(), &p, mode, "alloc-test").unwrap());
    let (broker, mut port_ctl) = control::channel(wire.clone(), std::time::Duration::from_secs(1));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let zs =
        ZenohSettings { enabled: true, mode: ZenohMode::Peer, listen: vec![endpoint.clone()], ..Default::default() };
    let (zc, zsink, zh) = zt::start(&zs, wire.clone(), broker.clone(), std::time::Duration::from_secs(1)).unwrap();
    let iox = iox2::Iox2Settings { prefix: Some(format!("{tag}_")), ..Default::default() };
    let (ic, isink) = iox2::create_rt(&iox, wire.clone()).unwrap();
    // The request-response services (on their own thread) let a client open the plant; the
    // observer's ports live on this thread, outside the measured window.
    let services = iox2::Iox2Services::start(&iox, wire.clone(), broker).unwrap();
    let mut observer = (sink == Sink::Iceoryx2).then(|| {
        let o = aeroplant_proto::client::Iox2Options {
            prefix: iox.prefix.clone(),
            observer: true,
            node_name: format!("{tag}-observer"),
            ..Default::default()
        };
        aeroplant_proto::client::Iox2Transport::open(keys.id.as_str(), &o).unwrap()
    });

    // A subscriber of the state key (the plant's publisher then has a match).
    let cfg = aeroplant_proto::client::hermetic_config("peer", &[], std::slice::from_ref(&endpoint), None).unwrap();
    let sub_session = zenoh::open(cfg).wait().unwrap();
    let received = Arc::new(AtomicU64::new(0));
    let r2 = received.clone();
    let _sub = sub_session
        .declare_subscriber(keys.state.clone())
        .callback(move |_| _ = r2.fetch_add(1, Ordering::Relaxed))
        .wait()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(800));

    let mut fan = Fanout::new();
    fan.sources.push(Box::new(zc));
    fan.sources.push(Box::new(ic));
    match sink {
        Sink::Zenoh => fan.sinks.push(Box::new(zsink)),
        Sink::Iceoryx2 => fan.sinks.push(Box::new(isink)),
    }
    let settings = RuntimeSettings { mode, status_every: 100, realtime: RealtimeSettings::OFF, ..Default::default() };
    let mut rt = Runtime::new(p, settings, MockClock::new(1_000_000)).unwrap();
    let stop = AtomicBool::new(false);
    let next = std::rc::Rc::new(Cell::new(None));
    let mut echo = EchoController { next: next.clone(), seq: 0 };

    /// Lockstep: every state goes to the real sinks and to the in-process controller.
    struct Both<'a, 'b> {
        real: &'a mut aeroplant::transport::FanoutStates<'b>,
        note: NoteSink,
    }
    impl StateSink for Both<'_, '_> {
        fn publish(&mut self, s: &OutgoingState) {
            self.real.publish(s);
            self.note.publish(s);
        }
        fn publish_status(&mut self, s: &aeroplant::runtime::RuntimeStatus) {
            self.real.publish_status(s);
        }
    }

    // Warm-up (first publications open the iceoryx2 and zenoh paths), then the measured run.
    let mut measured = (0, 0);
    for (round, steps) in [(0, 200u64), (1, 3000u64)] {
        let (n, rep) = {
            let (mut commands, mut states) = fan.split();
            count(|| match mode {
                Mode::Lockstep => {
                    let mut both = Both {
                        real: &mut states,
                        note: NoteSink { next: next.clone(), last: OutgoingState::default() },
                    };
                    let mut io = Io { commands: &mut echo, states: &mut both, control: &mut port_ctl };
                    rt.run(&mut io, &stop, Some(steps))
                }
                _ => {
                    let mut io = Io { commands: &mut commands, states: &mut states, control: &mut port_ctl };
                    rt.run(&mut io, &stop, Some(steps))
                }
            })
        };
        if round == 1 {
            // Steps of the measured run alone (step_index counts the warm-up too).
            measured = (n, steps.min(rep.status.step_index));
        }
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let mut iox2_states_received = 0;
    if let Some(o) = &mut observer {
        while o.try_recv_sample().unwrap().is_some() {
            iox2_states_received += 1;
        }
    }
    let out = RealRun {
        allocations: measured.0,
        steps: measured.1,
        zenoh_states_received: received.load(Ordering::Relaxed),
        iox2_states_received,
    };
    drop(observer);
    drop(rt);
    drop(fan);
    services.shutdown();
    drop(_sub);
    let _ = sub_session.close().wait();
    assert!(zh.shutdown(std::time::Duration::from_secs(5)), "zenoh shut down");
    out
}

fn free_port(from: u16) -> u16 {
    (from..from + 2000).find(|&p| std::net::TcpListener::bind(("127.0.0.1", p)).is_ok()).expect("a free port")
}

#[test]
fn runtime_loop_through_the_real_zenoh_and_iceoryx2_adapters() {
    let base = 20_000 + (std::process::id() % 20_000) as u16;
    for mode in [Mode::Batch, Mode::FreeRunning, Mode::Lockstep] {
        for sink in [Sink::Zenoh, Sink::Iceoryx2] {
            let r = run_through_real_transports(mode, sink, free_port(base));
            let per_step = r.allocations as f64 / r.steps as f64;
            eprintln!(
                "{mode:?}, {sink:?} sink: {} allocations in {} steps ({per_step:.2} per step; {} states reached the \
                 zenoh subscriber, {} the iceoryx2 one)",
                r.allocations, r.steps, r.zenoh_states_received, r.iox2_states_received
            );
            assert_eq!(r.steps, 3000, "{mode:?}: the measured run stopped early");
            match sink {
                Sink::Zenoh => {
                    assert!(r.zenoh_states_received > 0, "{mode:?}: the zenoh sink published nothing (no match?)")
                }
                Sink::Iceoryx2 => {
                    assert!(r.iox2_states_received > 0, "{mode:?}: the iceoryx2 subscriber received no state")
                }
            }
            match (mode, sink) {
                // Free-running and batch: the zenoh sink hands states to its I/O thread through a
                // wait-free ring: nothing allocates on the real-time thread.
                (Mode::FreeRunning | Mode::Batch, Sink::Zenoh) => {
                    assert_eq!(r.allocations, 0, "{mode:?}: the zenoh sink allocated {} times", r.allocations)
                }
                // iceoryx2 0.10 allocates once per published state inside iceoryx2, with or without
                // a connected subscriber and listener: every loan of a sample (`loan_uninit`,
                // `loan`, and `send_copy`, which loans) puts the sample's shared state into a new
                // `Rc` (the single-threaded `ipc` service's reference-counted pointer); `notify`
                // allocates only when the set of listeners changes (warm-up). Measured: 3000 or
                // 3001 in 3000 steps, in every mode. Bounded here, so more shows; removing it
                // needs a change in iceoryx2 or publishing from another thread.
                (_, Sink::Iceoryx2) => {
                    assert!(
                        r.allocations <= r.steps + 1,
                        "{mode:?}: the iceoryx2 sink allocated {per_step:.3} times per step"
                    )
                }
                // Lockstep puts each state to zenoh from this thread (no wall-clock deadline, and a
                // hop to the I/O thread would cost a wake-up per step; docs/lockstep.md): zenoh's
                // put allocates a payload buffer and its own bookkeeping (measured ~2.4 per step).
                (Mode::Lockstep, Sink::Zenoh) => {
                    assert!(per_step <= 4.0, "lockstep: {per_step:.2} allocations per step through zenoh")
                }
            }
        }
    }
}

/// Where the iceoryx2 sink's one allocation per state comes from: iceoryx2 itself allocates on
/// every loan of a sample (the sample's shared state goes into a new `Rc`), and `send_copy`
/// loans. No publishing API of iceoryx2 0.10 avoids it. Should this start failing with zero, a
/// newer iceoryx2 loans without allocating and the bound above can become zero.
#[test]
fn an_iceoryx2_loan_allocates_once_inside_iceoryx2() {
    use iceoryx2::prelude::*;
    let prefix = format!("alloc{}loan_", std::process::id());
    let cfg = aeroplant_proto::client::iox2_config(Some(&prefix)).unwrap();
    let node = NodeBuilder::new()
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let name = ServiceName::new(&format!("aeroplant/{prefix}/loan")).unwrap();
    let svc = node.service_builder(&name).publish_subscribe::<u64>().open_or_create().unwrap();
    let publisher = svc.publisher_builder().create().unwrap();
    let sub = svc.subscriber_builder().create().unwrap();
    for _ in 0..10 {
        publisher.send_copy(1).unwrap();
    }
    let (n, _) = count(|| {
        for k in 0..100u64 {
            let sample = publisher.loan_uninit().unwrap();
            sample.write_payload(k).send().unwrap();
        }
    });
    assert_eq!(n, 100, "iceoryx2 loan + write in place + send: {n} allocations in 100 sends");
    let (n, _) = count(|| {
        for _ in 0..100 {
            drop(publisher.loan_uninit().unwrap());
        }
    });
    assert_eq!(n, 100, "iceoryx2 loan alone: {n} allocations in 100 loans");
    while sub.receive().unwrap().is_some() {}
}
