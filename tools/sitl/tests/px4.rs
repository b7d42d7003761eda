//! PX4's frames through the decoder and the link logic, as PX4 sends them on connecting.

use aeroplant_sitl::mavlink::*;
use aeroplant_sitl::px4::*;

fn frames(msgs: &[Message]) -> Vec<u8> {
    let mut s = Sender::new(1, 1);
    let mut out = Vec::new();
    for m in msgs {
        let mut b = [0u8; MAX_FRAME_LEN];
        let n = s.encode(m, &mut b).unwrap();
        out.extend_from_slice(&b[..n]);
    }
    out
}

#[test]
fn connection_sequence_and_lockstep_cycles() {
    let act = |t: u64, armed: bool, c0: f32| {
        let mut controls = [0.0; 16];
        controls[0] = c0;
        Message::HilActuatorControls(HilActuatorControls {
            time_usec: t,
            flags: HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
            controls,
            mode: 1 | if armed { MAV_MODE_FLAG_SAFETY_ARMED } else { 0 },
        })
    };
    let stream = frames(&[
        Message::Heartbeat(Heartbeat { autopilot: MAV_AUTOPILOT_PX4, mavlink_version: 3, ..Default::default() }),
        Message::CommandLong(CommandLong {
            command: MAV_CMD_SET_MESSAGE_INTERVAL,
            param1: 115.0,
            param2: 5000.0,
            ..Default::default()
        }),
        Message::CommandLong(CommandLong { command: 400, ..Default::default() }),
        act(4000, false, 0.0),
        act(8000, true, 0.5),
        act(4000, false, 0.0),
    ]);
    let mut dec = Decoder::new();
    let mut link = Px4Link::new();
    let mut events = Vec::new();
    dec.feed(&stream, |f| events.push(link.handle(&f.unwrap())));
    assert_eq!(events[0], Px4Event::Heartbeat { armed: false });
    assert_eq!(events[1], Px4Event::GroundTruthRequested { interval_us: 5000.0 });
    assert_eq!(events[2], Px4Event::Ignored { msg_id: 76 });
    assert!(matches!(
        events[3],
        Px4Event::Actuators { time_usec: 4000, armed: false, lockstep: true, restarted: false, .. }
    ));
    match events[4] {
        Px4Event::Actuators { controls, armed: true, restarted: false, .. } => assert_eq!(controls[0], 0.5),
        e => panic!("{e:?}"),
    }
    assert!(matches!(events[5], Px4Event::Actuators { restarted: true, .. }), "time went back: PX4 restarted");
    assert_eq!((link.heartbeats, link.lockstep, link.ground_truth_interval_us), (1, Some(true), Some(5000.0)));
    assert!(!link.armed);
}

#[test]
fn sensor_clock_steps_in_whole_microseconds() {
    let mut c = SensorClock::new(0.004, 1_000_000);
    assert_eq!((c.tick(), c.tick(), c.tick()), (1_000_000, 1_004_000, 1_008_000));
    assert_eq!(c.dt_s(), 0.004);
    // 1/3 ms rounds to 333 µs; the plant must integrate over dt_s(), not the requested step
    let c = SensorClock::new(1.0 / 3000.0, 0);
    assert_eq!(c.dt_usec, 333);
    assert_eq!(SensorClock::new(f64::NAN, 0).dt_usec, 1);
    assert_eq!(SensorClock::new(0.0, 0).dt_usec, 1);
}
