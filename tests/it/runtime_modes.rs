//! Lockstep determinism (two runs, pause invariance, offline equivalence), control operations,
//! pacing and overrun policies, divergence handling, statistics. MockClock only; no timing
//! assertions against the real clock.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use aeroplant::plant::synthetic::{model_from_matrices, synthetic_aircraft};
use aeroplant::plant::{ActuatorSpec, DiscretePlant, PlantOptions};
use aeroplant::runtime::io::{flags, loopback, NoCommands, NoControl, NullSink, OutgoingState};
use aeroplant::runtime::{
    simulate, Clock, ControlOp, ControlRequest, FixedStr, Histogram, IncomingCommand, Inputs, Io, MockClock, Mode,
    OverrunPolicy, PaceResult, Pacer, RunEnd, Runtime, RuntimeSettings, WaitStrategy,
};
use nalgebra::dmatrix;

fn plant() -> DiscretePlant {
    let syn = synthetic_aircraft(4, 3, &["elevator", "aileron"], 21);
    DiscretePlant::new(&syn.model, &[ActuatorSpec::default(); 2], PlantOptions::new(2e-3)).unwrap()
}

/// A deterministic controller: pitch feedback plus a doublet, as a function of the state.
fn control_law(s: &OutgoingState, theta_i: usize, q_i: usize) -> [f64; 2] {
    let k = s.step_index;
    let doublet = if (50..100).contains(&k) {
        0.02
    } else if (100..150).contains(&k) {
        -0.02
    } else {
        0.0
    };
    let e = (-0.5 * s.values[theta_i] - 0.1 * s.values[q_i] + doublet).clamp(-0.3, 0.3);
    [e, 0.01 * ((k / 40) % 2) as f64]
}

struct LockstepRun {
    states: Vec<OutgoingState>,
    commands: Vec<Vec<f64>>,
    future_step: u64,
    replies: usize,
}

/// Runtime on its own thread (lockstep, MockClock); controller on this thread over loopback.
fn lockstep_run(n: u64, pause_at: Option<u64>, bogus_at: Option<u64>) -> LockstepRun {
    let p = plant();
    let (ti, qi) = (p.output_index("theta").unwrap(), p.output_index("q").unwrap());
    let settings = RuntimeSettings { mode: Mode::Lockstep, ..Default::default() };
    let clock = MockClock::new(0);
    let mut rt = Runtime::new(p, settings, clock.clone()).unwrap();
    let (mut ctx, mut crx) = loopback::commands(8);
    let (mut stx, mut srx) = loopback::states(64);
    let (mut cli, mut srv) = loopback::control(8);
    let stop = Arc::new(AtomicBool::new(false));
    let st = stop.clone();
    let h = std::thread::spawn(move || {
        let r = rt.run(&mut Io { commands: &mut crx, states: &mut stx, control: &mut srv }, &st, Some(n));
        (r, rt)
    });
    let mut out = LockstepRun { states: Vec::new(), commands: Vec::new(), future_step: 0, replies: 0 };
    let mut seq = 0;
    let mut expect = 0u64;
    while expect <= n {
        let Some(s) = srx.recv() else {
            if h.is_finished() && expect < n {
                panic!("runtime ended early");
            }
            std::thread::yield_now();
            continue;
        };
        if s.step_index < expect {
            continue; // a re-publication of a state we already answered
        }
        assert_eq!(s.step_index, expect);
        assert!(s.flags & flags::LOCKSTEP != 0);
        out.states.push(s);
        if expect == n {
            break;
        }
        if pause_at == Some(expect) {
            cli.request(ControlRequest { id: 1, op: ControlOp::Pause });
            // While paused, a command for this step is not consumed; wall (mock) time passes.
            for _ in 0..1000 {
                clock.advance(1_000_000);
                std::thread::yield_now();
            }
            cli.request(ControlRequest { id: 2, op: ControlOp::Resume });
        }
        if bogus_at == Some(expect) {
            seq += 1;
            ctx.send(IncomingCommand::new(expect + 7, seq, 0, &[0.1, 0.1]));
            // Let the runtime take (and reject) it alone before the real one is sent.
            while ctx.pending() > 0 {
                std::thread::yield_now();
            }
        }
        let u = control_law(&s, ti, qi);
        seq += 1;
        ctx.send(IncomingCommand::new(expect, seq, 0, &u));
        out.commands.push(u.to_vec());
        expect += 1;
    }
    let (rep, rt) = h.join().unwrap();
    assert_eq!(rep.end, RunEnd::Limit);
    assert_eq!(rt.step_index(), n);
    out.future_step = rep.status.commands.rejected_future_step;
    while cli.reply().is_some() {
        out.replies += 1;
    }
    out
}

fn bits(s: &OutgoingState) -> Vec<u64> {
    s.values().iter().map(|v| v.to_bits()).collect()
}

#[test]
fn lockstep_is_bit_identical_across_runs_pauses_and_offline() {
    let n = 300;
    let a = lockstep_run(n, None, None);
    let b = lockstep_run(n, Some(120), Some(200));
    assert_eq!(a.states.len(), n as usize + 1);
    assert_eq!(b.replies, 2, "pause and resume acknowledged");
    assert!(b.future_step >= 1, "command for a future step rejected and counted");
    for (x, y) in a.states.iter().zip(&b.states) {
        assert_eq!(x.step_index, y.step_index);
        assert_eq!(x.sim_time_ns, y.sim_time_ns);
        assert_eq!(bits(x), bits(y), "step {}", x.step_index);
    }
    assert_eq!(a.commands, b.commands);

    // Offline simulation of the same command sequence gives the same bits.
    let mut p = plant();
    let sim = simulate(&mut p, Inputs::Rows(&a.commands), n).unwrap();
    assert_eq!(sim.rows.len(), n as usize);
    for (row, s) in sim.rows.iter().zip(&a.states[1..]) {
        assert_eq!(row.step_index, s.step_index);
        assert_eq!(row.sim_time_ns, s.sim_time_ns);
        let rb: Vec<u64> = row.y.iter().map(|v| v.to_bits()).collect();
        assert_eq!(rb, bits(s), "offline vs lockstep at step {}", s.step_index);
    }
}

#[test]
fn control_operations_are_acknowledged_or_refused_with_a_reason() {
    let settings = RuntimeSettings {
        mode: Mode::FreeRunning,
        realtime: aeroplant::runtime::RealtimeSettings::OFF,
        ..Default::default()
    };
    let mut rt = Runtime::new(plant(), settings, MockClock::new(1_000)).unwrap();
    let (mut cli, mut srv) = loopback::control(16);
    let (mut stx, mut srx) = loopback::states(1024);
    let (mut ctx, mut crx) = loopback::commands(4);
    let stop = AtomicBool::new(false);
    let theta = rt.plant().output_index("theta").unwrap();
    let mut run = |rt: &mut Runtime<MockClock>, n: u64, srv: &mut loopback::ControlServer| {
        rt.run(&mut Io { commands: &mut crx, states: &mut stx, control: srv }, &stop, Some(n))
    };
    let req = |id, op| ControlRequest { id, op };
    let ic = |name: &str, value| ControlOp::SetInitialCondition { name: FixedStr::from_str(name), value };

    ctx.send(IncomingCommand::new(0, 1, 0, &[0.05, 0.0]));
    run(&mut rt, 20, &mut srv);
    assert_eq!(rt.step_index(), 20);

    cli.request(req(10, ControlOp::Pause));
    run(&mut rt, 20, &mut srv);
    let r = cli.reply().unwrap();
    assert!(r.accepted && r.id == 10 && r.reason.is_empty());
    assert_eq!(rt.step_index(), 20, "paused: no steps");
    while let Some(s) = srx.recv() {
        if s.step_index == 20 && s.seq > 25 {
            assert!(s.flags & flags::PAUSED != 0);
        }
    }

    cli.request(req(11, ic("theta", 0.1)));
    cli.request(req(12, ic("no_such_output", 1.0)));
    cli.request(req(13, ic("delta_elevator", 5.0)));
    run(&mut rt, 1, &mut srv);
    let r = cli.reply().unwrap();
    assert!(r.accepted && r.id == 11);
    assert_eq!(rt.outputs()[theta], 0.1, "IC applied while paused");
    let r = cli.reply().unwrap();
    assert!(!r.accepted && r.id == 12);
    assert!(r.reason.as_str().contains("no_such_output"), "{}", r.reason);
    assert!(r.reason.as_str().contains("unknown output"), "{}", r.reason);
    let r = cli.reply().unwrap();
    assert!(!r.accepted && r.reason.as_str().contains("limits"), "{}", r.reason);

    cli.request(req(14, ControlOp::Resume));
    run(&mut rt, 10, &mut srv);
    assert!(cli.reply().unwrap().accepted);
    assert_eq!(rt.step_index(), 30);

    cli.request(req(15, ControlOp::ResetToTrim));
    run(&mut rt, 1, &mut srv);
    assert!(cli.reply().unwrap().accepted);
    let st = rt.status();
    assert_eq!(st.epoch, 1);
    assert_eq!(st.step_index, 1, "a reset restarts the step index (this tick then stepped once)");
    assert_eq!(st.sim_time_ns, rt.dt_ns(), "and the simulated time");
    assert_eq!(st.controls_accepted, 4);
    assert_eq!(st.controls_refused, 2);

    // Step: refused while free-running, then 3 steps one per tick while paused.
    cli.request(req(20, ControlOp::Step { steps: 3 }));
    run(&mut rt, 1, &mut srv);
    let r = cli.reply().unwrap();
    assert!(!r.accepted && r.reason.as_str().contains("only in lockstep or while paused"), "{}", r.reason);
    let k = rt.step_index();
    cli.request(req(21, ControlOp::Pause));
    cli.request(req(22, ControlOp::Step { steps: 0 }));
    cli.request(req(23, ControlOp::Step { steps: 3 }));
    run(&mut rt, 10, &mut srv);
    let (a, z, b) = (cli.reply().unwrap(), cli.reply().unwrap(), cli.reply().unwrap());
    assert!(a.accepted && !z.accepted && b.accepted, "{}", z.reason);
    assert!(z.reason.as_str().contains("steps must be 1 to"), "{}", z.reason);
    assert_eq!(rt.step_index(), k + 3, "three steps while paused, then none");
    cli.request(req(24, ControlOp::Resume));
    run(&mut rt, 1, &mut srv);
    assert!(cli.reply().unwrap().accepted);

    cli.request(req(16, ControlOp::Stop));
    let rep = run(&mut rt, 1000, &mut srv);
    assert_eq!(rep.end, RunEnd::StopRequested);
}

/// Every wait strategy wakes on the deadline grid (a mock clock has no wake-up error); a stall
/// during the coarse sleep of `sleep-spin` is lateness, not a host stall (the thread was asleep).
#[test]
fn wait_strategies_wake_on_the_grid() {
    let period = 1_000_000;
    for wait in [
        WaitStrategy::Sleep,
        WaitStrategy::SleepSpin { margin_ns: 200_000 },
        WaitStrategy::Slices { slice_ns: 300_000 },
        WaitStrategy::SlicesSpin { slice_ns: 300_000, margin_ns: 200_000 },
    ] {
        let clock = MockClock::new(0);
        let mut p = Pacer::with_wait(period, 0, OverrunPolicy::Skip, wait);
        for k in 0..5 {
            let PaceResult::Run(t) = p.wait(&clock) else { panic!() };
            assert_eq!((t.index, t.wake_ns, t.lateness_ns, t.host_stall), (k, k * period, 0, false), "{wait:?}");
        }
        clock.delay_next_sleep(2_500_000);
        let PaceResult::Run(t) = p.wait(&clock) else { panic!() };
        assert!(t.missed >= 1 && !t.host_stall, "{wait:?}: {t:?}");
    }
}

/// The spin of `slices-spin` absorbs what lateness its slices have (every sleep here wakes
/// 130 µs late: `slices` is late by that much, `slices-spin` with a 200 µs margin is on time), and
/// a spin that loses its CPU is a host stall, counted apart.
#[test]
fn slices_spin_absorbs_slice_lateness_and_names_host_stalls() {
    let period = 1_000_000;
    let late = |wait: WaitStrategy| {
        let clock = MockClock::new(0);
        clock.set_sleep_overshoot(130_000);
        let mut p = Pacer::with_wait(period, 0, OverrunPolicy::Skip, wait);
        p.wait(&clock);
        let PaceResult::Run(t) = p.wait(&clock) else { panic!() };
        (t.lateness_ns, t.host_stall)
    };
    assert_eq!(late(WaitStrategy::Slices { slice_ns: 100_000 }), (130_000, false));
    assert_eq!(late(WaitStrategy::SlicesSpin { slice_ns: 100_000, margin_ns: 200_000 }), (0, false));
    // A margin shorter than the slices' lateness: the last slice (to 950 µs) wakes at 1080 µs.
    assert_eq!(late(WaitStrategy::SlicesSpin { slice_ns: 100_000, margin_ns: 50_000 }), (80_000, false));

    let clock = MockClock::new(0);
    let mut p = Pacer::with_wait(
        period,
        0,
        OverrunPolicy::Skip,
        WaitStrategy::SlicesSpin { slice_ns: 100_000, margin_ns: 200_000 },
    );
    p.wait(&clock);
    clock.stall_next_spin(1_200_000);
    let PaceResult::Run(t) = p.wait(&clock) else { panic!() };
    assert_eq!((t.missed, t.lateness_ns, t.host_stall), (1, 1_200_000, true));
}

#[test]
fn pacer_overrun_policies() {
    let period = 1_000_000;
    // Skip: a 3.5-period stall drops three grid ticks.
    let clock = MockClock::new(0);
    let mut p = Pacer::with_wait(period, 0, OverrunPolicy::Skip, WaitStrategy::Sleep);
    let PaceResult::Run(t0) = p.wait(&clock) else { panic!() };
    assert_eq!((t0.index, t0.lateness_ns), (0, 0));
    clock.delay_next_sleep(3_500_000);
    let PaceResult::Run(t1) = p.wait(&clock) else { panic!() };
    assert_eq!((t1.index, t1.missed, t1.skipped, t1.lateness_ns), (1, 3, 3, 3_500_000));
    assert_eq!(p.next_deadline_ns(), 5 * period);
    let PaceResult::Run(t2) = p.wait(&clock) else { panic!() };
    assert_eq!((t2.index, t2.lateness_ns), (5, 0));

    // CatchUp: the missed ticks run back to back (no sleep), then the grid is met again.
    let clock = MockClock::new(0);
    let mut p = Pacer::with_wait(period, 0, OverrunPolicy::CatchUp, WaitStrategy::Sleep);
    p.wait(&clock);
    clock.delay_next_sleep(3_500_000);
    let mut idx = vec![];
    let mut wakes = vec![];
    for _ in 0..6 {
        let PaceResult::Run(t) = p.wait(&clock) else { panic!() };
        idx.push(t.index);
        wakes.push(t.wake_ns);
    }
    assert_eq!(idx, vec![1, 2, 3, 4, 5, 6]);
    assert_eq!(wakes, vec![4_500_000, 4_500_000, 4_500_000, 4_500_000, 5_000_000, 6_000_000]);

    // Fault.
    let clock = MockClock::new(0);
    let mut p = Pacer::with_wait(period, 0, OverrunPolicy::Fault, WaitStrategy::Sleep);
    p.wait(&clock);
    clock.delay_next_sleep(1_000_000);
    assert!(matches!(p.wait(&clock), PaceResult::Fault(t) if t.missed == 1));
}

#[test]
fn free_running_statistics_and_fault_policy() {
    for policy in [OverrunPolicy::Skip, OverrunPolicy::Fault] {
        let settings = RuntimeSettings {
            mode: Mode::FreeRunning,
            overrun_policy: policy,
            wait: WaitStrategy::Sleep,
            ..Default::default()
        };
        let clock = MockClock::new(0);
        clock.set_sleep_overshoot(20_000); // every wake 20 µs late
        clock.set_per_read_advance(1_000); // each clock read costs 1 µs
        let mut rt = Runtime::new(plant(), settings, clock.clone()).unwrap();
        let stop = AtomicBool::new(false);
        let rep = rt.run(
            &mut Io { commands: &mut NoCommands, states: &mut NullSink, control: &mut NoControl },
            &stop,
            Some(100),
        );
        assert_eq!(rep.end, RunEnd::Limit);
        clock.delay_next_sleep(5_000_000);
        let rep = rt.run(
            &mut Io { commands: &mut NoCommands, states: &mut NullSink, control: &mut NoControl },
            &stop,
            Some(100),
        );
        let t = rep.status.timing;
        match policy {
            OverrunPolicy::Fault => {
                assert!(matches!(rep.end, RunEnd::Fault(_)), "{:?}", rep.end);
                assert_eq!(t.deadline_misses, 1);
            }
            _ => {
                assert_eq!(rep.end, RunEnd::Limit);
                assert_eq!(t.deadline_misses, 1);
                assert!(t.skipped >= 2, "{t:?}");
                assert!(t.overruns >= 1);
            }
        }
        assert!(t.lateness_ns.p50 >= 20_000 && t.lateness_ns.p50 < 23_000, "{t:?}");
        assert!(t.lateness_ns.max >= 5_000_000);
        assert!(t.compute_ns.p50 > 0);
    }
}

#[test]
fn histogram_quantiles_are_within_one_bucket() {
    let mut h = Histogram::new();
    for v in 1..=10_000u64 {
        h.record(v);
    }
    for (q, exact) in [(0.5, 5000.0), (0.99, 9900.0), (0.999, 9990.0)] {
        let got = h.quantile(q) as f64;
        assert!(got >= exact && got <= exact * 1.0625 + 1.0, "q{q}: {got}");
    }
    assert_eq!(h.quantile(1.0), 10_000);
    assert_eq!(h.max(), 10_000);
    let mut h = Histogram::new();
    for v in [0u64, 3, 15, 16, u64::MAX] {
        h.record(v);
    }
    assert_eq!(h.quantile(0.2), 0);
    assert_eq!(h.quantile(0.6), 15);
    assert_eq!(h.quantile(1.0), u64::MAX);
}

#[test]
fn divergence_in_batch_ends_the_run_and_free_running_flags_it() {
    let m = model_from_matrices(dmatrix![30.0], dmatrix![100.0, 0.0, 0.0], dmatrix![1.0], dmatrix![0.0, 0.0, 0.0]);
    let opts = PlantOptions { dt_s: 1e-2, allow_unstable: true, max_state_norm: 1e4 };
    for mode in [Mode::Batch, Mode::FreeRunning] {
        let p = DiscretePlant::new(&m, &[ActuatorSpec::default()], opts).unwrap();
        let mut rt = Runtime::new(p, RuntimeSettings { mode, ..Default::default() }, MockClock::new(0)).unwrap();
        let (mut ctx, mut crx) = loopback::commands(4);
        let (mut stx, mut srx) = loopback::states(4096);
        ctx.send(IncomingCommand::new(0, 1, 0, &[0.1]));
        let stop = AtomicBool::new(false);
        let rep = rt.run(&mut Io { commands: &mut crx, states: &mut stx, control: &mut NoControl }, &stop, Some(500));
        let mut last = None;
        while let Some(s) = srx.recv() {
            assert!(s.values().iter().all(|v| v.is_finite()));
            last = Some(s);
        }
        let last = last.unwrap();
        assert!(last.flags & flags::DIVERGED != 0);
        assert!(rep.status.diverged);
        match mode {
            Mode::Batch => assert_eq!(rep.end, RunEnd::Diverged),
            _ => assert_eq!(rep.end, RunEnd::Limit),
        }
        assert!(rt.clock().now_ns() > 0 || mode == Mode::Batch);
    }
}

#[test]
fn runtime_and_plant_can_move_to_a_real_time_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Runtime<aeroplant::runtime::MonotonicClock>>();
    assert_send::<aeroplant::runtime::RecordProducer>();
    assert_send::<aeroplant::runtime::io::loopback::CommandRx>();
    assert_send::<aeroplant::runtime::io::loopback::StateTx>();
    assert_send::<aeroplant::runtime::io::loopback::ControlServer>();
}

#[test]
fn lockstep_control_step_advances_without_commands() {
    let settings = RuntimeSettings { mode: Mode::Lockstep, ..Default::default() };
    let mut rt = Runtime::new(plant(), settings, MockClock::new(0)).unwrap();
    let (_ctx, mut crx) = loopback::commands(4);
    let (mut stx, mut srx) = loopback::states(64);
    let (mut cli, mut srv) = loopback::control(8);
    let stop = AtomicBool::new(false);
    cli.request(ControlRequest { id: 1, op: ControlOp::Step { steps: 5 } });
    let rep = rt.run(&mut Io { commands: &mut crx, states: &mut stx, control: &mut srv }, &stop, Some(5));
    assert_eq!(rep.end, RunEnd::Limit);
    assert!(cli.reply().unwrap().accepted);
    let steps: Vec<u64> = std::iter::from_fn(|| srx.recv()).map(|s| s.step_index).collect();
    assert_eq!(steps, vec![0, 1, 2, 3, 4, 5], "one published state per step, back to back");
    assert_eq!(rep.status.commands.received, 0);
}
