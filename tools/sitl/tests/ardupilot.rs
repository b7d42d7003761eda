//! ArduPilot's SITL JSON backend: servo packets, frame counts, the JSON reply.

use aeroplant_sitl::ardupilot::*;

/// A packet built field by field, independently of `ServoPacket::write`.
fn packet(magic: u16, rate: u16, count: u32, n: usize) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&magic.to_le_bytes());
    b.extend_from_slice(&rate.to_le_bytes());
    b.extend_from_slice(&count.to_le_bytes());
    for k in 0..n {
        b.extend_from_slice(&(1000 + 10 * k as u16).to_le_bytes());
    }
    b
}

#[test]
fn parses_16_and_32_channel_packets() {
    let p = ServoPacket::parse(&packet(18458, 400, 123_456, 16)).unwrap();
    assert_eq!((p.frame_rate_hz, p.frame_count, p.channels), (400, 123_456, 16));
    assert_eq!(p.pwm().len(), 16);
    assert_eq!((p.pwm()[0], p.pwm()[15]), (1000, 1150));
    assert!(p.pwm_us[16..].iter().all(|&x| x == 0));
    let p = ServoPacket::parse(&packet(29569, 50, 7, 32)).unwrap();
    assert_eq!((p.frame_rate_hz, p.frame_count, p.channels, p.pwm()[31]), (50, 7, 32, 1310));
    // write() gives back the same bytes
    let mut out = [0u8; PACKET_LEN_32];
    let n = p.write(&mut out).unwrap();
    assert_eq!(&out[..n], &packet(29569, 50, 7, 32)[..]);
}

#[test]
fn rejects_wrong_sizes_and_magic_with_a_clear_error() {
    let mut short = packet(18458, 400, 1, 16);
    short.pop();
    assert_eq!(ServoPacket::parse(&short), Err(ServoPacketError::WrongSize { magic: 18458, expected: 40, len: 39 }));
    let mut long = packet(18458, 400, 1, 16);
    long.push(0);
    assert_eq!(
        ServoPacket::parse(&long).unwrap_err().to_string(),
        "ArduPilot servo packet: magic 18458 needs 40 bytes, got 41"
    );
    // a 32-channel magic on a 16-channel body
    assert_eq!(
        ServoPacket::parse(&packet(29569, 400, 1, 16)),
        Err(ServoPacketError::WrongSize { magic: 29569, expected: 72, len: 40 })
    );
    let err = ServoPacket::parse(&packet(12345, 400, 1, 16)).unwrap_err();
    assert_eq!(err, ServoPacketError::BadMagic { magic: 12345 });
    assert_eq!(
        err.to_string(),
        "ArduPilot servo packet: magic 12345 is neither 18458 (16 channels) nor 29569 (32 channels)"
    );
    assert_eq!(ServoPacket::parse(&[0x1a]), Err(ServoPacketError::TooShort { len: 1 }));
    assert_eq!(ServoPacket::parse(&[]), Err(ServoPacketError::TooShort { len: 0 }));
}

#[test]
fn frame_counts_next_repeat_skip_reset_and_wrap() {
    let mut t = FrameTracker::new();
    assert_eq!(t.observe(10), FrameEvent::First);
    assert_eq!(t.observe(11), FrameEvent::Next);
    // ArduPilot re-sends the same frame when it got no answer: do not step.
    let r = t.observe(11);
    assert_eq!(r, FrameEvent::Repeat);
    assert!(!r.steps());
    assert_eq!(t.observe(14), FrameEvent::Skipped { missed: 2 });
    // SITL restarted: the count starts again from a small value.
    let r = t.observe(0);
    assert_eq!(r, FrameEvent::Reset { last: 14, now: 0 });
    assert!(r.steps());
    assert_eq!(t.observe(1), FrameEvent::Next);
    let mut t = FrameTracker::new();
    t.observe(u32::MAX);
    assert_eq!(t.observe(0), FrameEvent::Next, "the counter wraps");
    assert_eq!(t.last(), Some(0));
}

fn state() -> JsonState {
    JsonState {
        timestamp: 12.5,
        imu: JsonImu { gyro: [0.01, -0.02, 0.35], accel_body: [0.5, 0.1, -9.80665] },
        position: [100.0, -20.25, -150.0],
        quaternion: [0.9238795325112867, 0.0, 0.0, 0.3826834323650898],
        velocity: [17.7, 17.7, -0.5],
        airspeed: Some(25.0),
        velocity_wind: Some([1.0, 0.0, 0.0]),
        rng_1: None,
        no_time_sync: None,
        no_lockstep: None,
    }
}

#[test]
fn json_frame_is_newline_framed_compact_and_parses_back() {
    let s = state();
    let mut out = Vec::new();
    s.write_frame(&mut out).unwrap();
    let text = std::str::from_utf8(&out).unwrap();
    assert!(text.starts_with('\n') && text.ends_with('\n'), "{text:?}");
    assert_eq!(text.matches('\n').count(), 2);
    assert!(!text.contains(' '), "ArduPilot's parser needs compact JSON: {text}");
    let v: serde_json::Value = serde_json::from_str(text.trim()).unwrap();
    assert_eq!(v["timestamp"], 12.5);
    assert_eq!(v["imu"]["accel_body"][2], -9.80665);
    assert_eq!(v["imu"]["gyro"][2], 0.35);
    assert_eq!(v["position"][1], -20.25);
    assert_eq!(v["quaternion"][0], 0.9238795325112867);
    assert_eq!(v["velocity"][2], -0.5);
    assert_eq!(v["airspeed"], 25.0);
    assert_eq!(v["velocity_wind"][0], 1.0);
    assert!(v.get("rng_1").is_none() && v.get("no_lockstep").is_none(), "absent optionals are omitted");
    assert!(v.get("attitude").is_none());
}

/// ArduPilot finds each key with strstr on the bare name and reads right after `":`; the
/// first occurrence of every key's name must therefore be that key.
#[test]
fn every_key_is_found_first_where_ardupilot_looks() {
    let mut s = state();
    s.rng_1 = Some(3.5);
    s.no_time_sync = Some(true);
    s.no_lockstep = Some(false);
    let mut out = Vec::new();
    s.write_frame(&mut out).unwrap();
    let text = std::str::from_utf8(&out).unwrap();
    for key in [
        "timestamp",
        "gyro",
        "accel_body",
        "position",
        "quaternion",
        "velocity",
        "airspeed",
        "velocity_wind",
        "rng_1",
        "no_time_sync",
        "no_lockstep",
    ] {
        let at = text.find(key).unwrap_or_else(|| panic!("{key} missing"));
        assert_eq!(&text[at + key.len()..at + key.len() + 2], "\":", "{key}: first occurrence is not the key");
        let after = &text[at + key.len() + 2..];
        assert!(
            after.starts_with('[')
                || after.starts_with(|c: char| c == '-' || c.is_ascii_digit())
                || after.starts_with("true")
                || after.starts_with("false"),
            "{key}: value does not start right after the colon: {after}"
        );
    }
}

#[test]
fn non_finite_values_are_rejected_naming_the_field() {
    let mut s = state();
    s.imu.accel_body[1] = f64::NAN;
    let mut out = b"keep".to_vec();
    let err = s.write_frame(&mut out).unwrap_err();
    assert_eq!(err, JsonStateError::NonFinite { field: "imu.accel_body" });
    assert_eq!(err.to_string(), "ArduPilot JSON state: field imu.accel_body is not finite");
    assert_eq!(out, b"keep", "nothing is appended on error");
    let mut s = state();
    s.airspeed = Some(f64::INFINITY);
    assert_eq!(s.write_frame(&mut out), Err(JsonStateError::NonFinite { field: "airspeed" }));
}

#[test]
fn reusing_the_buffer_does_not_reallocate() {
    let s = state();
    let mut out = Vec::with_capacity(512);
    s.write_frame(&mut out).unwrap();
    let (ptr, cap) = (out.as_ptr(), out.capacity());
    for _ in 0..100 {
        out.clear();
        s.write_frame(&mut out).unwrap();
    }
    assert_eq!((out.as_ptr(), out.capacity()), (ptr, cap));
}
