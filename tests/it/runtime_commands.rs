//! Command validation counters, latest-wins hold, and the watchdog policies (MockClock).

use std::sync::atomic::AtomicBool;

use aeroplant::plant::synthetic::synthetic_aircraft;
use aeroplant::plant::{ActuatorLimits, ActuatorSpec, DiscretePlant, PlantOptions};
use aeroplant::runtime::io::{flags, loopback, NoControl, OutgoingState};
use aeroplant::runtime::{
    CommandProcessor, IncomingCommand, Io, MockClock, Mode, Rejection, Runtime, RuntimeSettings, WatchdogPolicy,
    WatchdogSettings, MAX_SURFACES,
};

fn limits() -> Vec<ActuatorLimits> {
    vec![ActuatorLimits { min: -0.3, max: 0.3, rate: 1.0 }; 2]
}

fn wd(policy: WatchdogPolicy) -> WatchdogSettings {
    WatchdogSettings { timeout_ns: 50_000_000, policy }
}

#[test]
fn stale_duplicate_nan_length_and_range_are_counted() {
    let mut p = CommandProcessor::new(&[0.0, 0.0], &limits(), wd(WatchdogPolicy::HoldLast), 0);
    let c = |seq: u64, v: &[f64]| IncomingCommand::new(0, seq, 0, v);
    assert_eq!(p.offer(&c(5, &[0.1, 0.2]), 1), Ok(()));
    assert_eq!(p.held(), &[0.1, 0.2]);
    assert_eq!(p.offer(&c(5, &[0.0, 0.0]), 2), Err(Rejection::Duplicate));
    assert_eq!(p.offer(&c(4, &[0.0, 0.0]), 3), Err(Rejection::Duplicate), "an older seq is not newer either");
    assert_eq!(p.offer(&c(6, &[f64::NAN, 0.0]), 4), Err(Rejection::NonFinite));
    assert_eq!(p.offer(&c(7, &[0.0, f64::INFINITY]), 4), Err(Rejection::NonFinite));
    assert_eq!(p.offer(&c(8, &[0.0]), 5), Err(Rejection::Length));
    assert_eq!(p.offer(&c(9, &[0.0, 0.0, 0.0]), 5), Err(Rejection::Length));
    let too_many = vec![0.0; MAX_SURFACES + 3];
    assert_eq!(p.offer(&c(9, &too_many), 5), Err(Rejection::Length));
    assert_eq!(p.offer(&c(10, &[0.31, 0.0]), 6), Err(Rejection::Range));
    assert_eq!(p.offer(&c(11, &[0.0, -0.5]), 6), Err(Rejection::Range));
    // Rejections changed nothing; a rejected seq does not advance the seq filter.
    assert_eq!(p.held(), &[0.1, 0.2]);
    assert_eq!(p.last_seq(), 5);
    assert_eq!(p.offer(&c(6, &[0.3, -0.3]), 7), Ok(()));
    let n = p.counters();
    assert_eq!(
        (
            n.received,
            n.commands_accepted,
            n.rejected_duplicate,
            n.rejected_nonfinite,
            n.rejected_length,
            n.rejected_range
        ),
        (11, 2, 2, 2, 3, 2)
    );
    assert_eq!(n.rejected(), 9);
    // Lockstep: a past step is stale, a later one a future step.
    assert_eq!(p.offer_lockstep(&IncomingCommand::new(3, 20, 0, &[0.0, 0.0]), 4, 8), Err(Rejection::Stale));
    assert_eq!(p.offer_lockstep(&IncomingCommand::new(5, 21, 0, &[0.0, 0.0]), 4, 8), Err(Rejection::FutureStep));
    assert_eq!(p.offer_lockstep(&IncomingCommand::new(4, 22, 0, &[0.0, 0.0]), 4, 8), Ok(()));
    assert_eq!((p.counters().rejected_stale, p.counters().rejected_future_step), (1, 1));
    // Seq 0 is "no command yet" (the protocol's cmd_seq_applied), so a first command needs seq ≥ 1.
    let mut q = CommandProcessor::new(&[0.0, 0.0], &limits(), wd(WatchdogPolicy::HoldLast), 0);
    assert_eq!(q.offer(&c(0, &[0.0, 0.0]), 1), Err(Rejection::Duplicate));
    assert_eq!(q.offer(&c(1, &[0.0, 0.0]), 1), Ok(()));
}

#[test]
fn watchdog_policies_on_the_processor() {
    let trim = [0.05, -0.02];
    for (policy, expect) in [
        (WatchdogPolicy::HoldLast, [0.1, 0.1]),
        (WatchdogPolicy::ReturnToTrim, trim),
        (WatchdogPolicy::Zero, [0.0, 0.0]),
    ] {
        let mut p = CommandProcessor::new(&trim, &limits(), wd(policy), 0);
        p.offer(&IncomingCommand::new(0, 1, 0, &[0.1, 0.1]), 10_000_000).unwrap();
        assert!(!p.update_watchdog(60_000_000), "timeout counts from the last valid command");
        assert!(p.update_watchdog(60_000_001));
        assert_eq!(p.held(), &expect, "{policy:?}");
        assert_eq!(p.counters().watchdog_trips, 1);
        assert!(p.update_watchdog(70_000_000));
        assert_eq!(p.counters().watchdog_trips, 1, "one trip per outage");
        // An invalid command does not clear the watchdog; a valid one does.
        let _ = p.offer(&IncomingCommand::new(0, 2, 0, &[f64::NAN, 0.0]), 71_000_000);
        assert!(p.update_watchdog(71_000_000));
        p.offer(&IncomingCommand::new(0, 3, 0, &[0.2, 0.2]), 72_000_000).unwrap();
        assert!(!p.update_watchdog(72_000_000));
        assert_eq!(p.held(), &[0.2, 0.2]);
    }
    // Zero is clamped into asymmetric limits.
    let l = vec![ActuatorLimits { min: 0.1, max: 0.4, rate: 1.0 }];
    let mut p = CommandProcessor::new(&[0.2], &l, wd(WatchdogPolicy::Zero), 0);
    p.update_watchdog(100_000_000);
    assert_eq!(p.held(), &[0.1]);
}

fn plant(trim: f64) -> DiscretePlant {
    let syn = synthetic_aircraft(1, 1, &["elevator", "aileron"], 3);
    let spec = ActuatorSpec { trim, ..Default::default() };
    DiscretePlant::new(&syn.model, &[spec, spec], PlantOptions::new(1e-3)).unwrap()
}

/// Free-running at 1 kHz on a MockClock: one command at the start, then silence.
fn run_watchdog(policy: WatchdogPolicy) -> (Vec<OutgoingState>, Runtime<MockClock>) {
    let settings = RuntimeSettings {
        mode: Mode::FreeRunning,
        watchdog: WatchdogSettings { timeout_ns: 50_000_000, policy },
        // A mock clock: no real-time thread setup (the default is SCHED_FIFO).
        realtime: aeroplant::runtime::RealtimeSettings::OFF,
        ..Default::default()
    };
    let clock = MockClock::new(5_000_000_000);
    let mut rt = Runtime::new(plant(0.02), settings, clock).unwrap();
    let (mut tx, mut rx) = loopback::commands(4);
    let (mut stx, mut srx) = loopback::states(1024);
    tx.send(IncomingCommand::new(0, 1, 0, &[0.1, -0.1]));
    let stop = AtomicBool::new(false);
    let mut io = Io { commands: &mut rx, states: &mut stx, control: &mut NoControl };
    let rep = rt.run(&mut io, &stop, Some(200));
    assert_eq!(rep.status.timing.ticks, 200);
    let mut states = Vec::new();
    while let Some(s) = srx.recv() {
        states.push(s);
    }
    (states, rt)
}

#[test]
fn watchdog_policies_in_the_free_running_loop() {
    for (policy, expect) in [
        (WatchdogPolicy::HoldLast, [0.1, -0.1]),
        (WatchdogPolicy::ReturnToTrim, [0.02, 0.02]),
        (WatchdogPolicy::Zero, [0.0, 0.0]),
    ] {
        let (states, rt) = run_watchdog(policy);
        assert_eq!(states.len(), 201, "initial state + one per tick");
        // The command arrived at tick 0 (t = 0 ms); stale after > 50 ms, i.e. from tick 51.
        let first_stale = states.iter().position(|s| s.flags & flags::WATCHDOG != 0).unwrap();
        // Tick k produces state k+1; the watchdog is evaluated before the step.
        assert_eq!(states[first_stale].step_index, 52, "{policy:?}");
        assert!(states[first_stale..].iter().all(|s| s.flags & flags::WATCHDOG != 0));
        let st = rt.status();
        assert!(st.watchdog_active);
        assert_eq!(st.commands.watchdog_trips, 1);
        assert_eq!(st.commands.commands_accepted, 1);
        let mut held = [0.0; 2];
        rt.plant().last_command(&mut held);
        for (h, e) in held.iter().zip(expect) {
            assert!((h - e).abs() < 1e-15, "{policy:?}: held {held:?}");
        }
        // No lateness on a mock clock, no misses.
        assert_eq!(st.timing.deadline_misses, 0);
        assert_eq!(st.timing.lateness_ns.max, 0);
    }
}

#[test]
fn latest_wins_in_the_loop_and_counters_in_status() {
    let settings = RuntimeSettings { mode: Mode::Batch, ..Default::default() };
    let mut rt = Runtime::new(plant(0.0), settings, MockClock::new(0)).unwrap();
    let (mut tx, mut rx) = loopback::commands(16);
    let (mut stx, _srx) = loopback::states(16);
    // Several pending commands: only the newest is seen by the plant.
    tx.send(IncomingCommand::new(0, 1, 0, &[0.05, 0.0]));
    tx.send(IncomingCommand::new(0, 2, 0, &[0.06, 0.0]));
    tx.send(IncomingCommand::new(0, 3, 0, &[0.07, 0.0]));
    let stop = AtomicBool::new(false);
    rt.run(&mut Io { commands: &mut rx, states: &mut stx, control: &mut NoControl }, &stop, Some(1));
    let mut held = [0.0; 2];
    rt.plant().last_command(&mut held);
    assert!((held[0] - 0.07).abs() < 1e-15);
    assert_eq!(rt.status().commands.received, 1);
    tx.send(IncomingCommand::new(0, 3, 0, &[0.0, 0.0])); // duplicate
    rt.run(&mut Io { commands: &mut rx, states: &mut stx, control: &mut NoControl }, &stop, Some(1));
    tx.send(IncomingCommand::new(0, 2, 0, &[0.0, 0.0])); // stale
    rt.run(&mut Io { commands: &mut rx, states: &mut stx, control: &mut NoControl }, &stop, Some(1));
    tx.send(IncomingCommand::new(0, 9, 0, &[0.0, 1.0])); // out of range
    rt.run(&mut Io { commands: &mut rx, states: &mut stx, control: &mut NoControl }, &stop, Some(1));
    tx.send(IncomingCommand::new(0, 10, 0, &[0.0])); // wrong length
    rt.run(&mut Io { commands: &mut rx, states: &mut stx, control: &mut NoControl }, &stop, Some(1));
    tx.send(IncomingCommand::new(0, 11, 0, &[f64::NAN, 0.0])); // NaN
    rt.run(&mut Io { commands: &mut rx, states: &mut stx, control: &mut NoControl }, &stop, Some(1));
    let c = rt.status().commands;
    assert_eq!(
        (c.commands_accepted, c.rejected_duplicate, c.rejected_range, c.rejected_length, c.rejected_nonfinite),
        (1, 2, 1, 1, 1)
    );
    rt.plant().last_command(&mut held);
    assert!((held[0] - 0.07).abs() < 1e-15, "rejected commands never reach the plant");
}
