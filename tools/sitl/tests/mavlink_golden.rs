//! The codec against pymavlink 2.4.50's frames (`tests/golden/mavlink_v2.json`, made by
//! `tests/golden/gen_golden.py`): same bytes on encode, same values on decode.

use aeroplant_sitl::mavlink::*;
use serde_json::Value;

const GOLDEN: &str = include_str!("golden/mavlink_v2.json");

fn u(f: &Value, k: &str) -> u64 {
    f[k].as_u64().unwrap_or_else(|| panic!("field {k}: not an unsigned integer: {}", f[k]))
}
fn i(f: &Value, k: &str) -> i64 {
    f[k].as_i64().unwrap_or_else(|| panic!("field {k}: not an integer: {}", f[k]))
}
fn x(f: &Value, k: &str) -> f32 {
    f[k].as_f64().unwrap_or_else(|| panic!("field {k}: not a number: {}", f[k])) as f32
}
fn arr<const N: usize>(f: &Value, k: &str) -> [f32; N] {
    let a = f[k].as_array().unwrap_or_else(|| panic!("field {k}: not an array"));
    assert_eq!(a.len(), N, "field {k}: length");
    let mut out = [0.0; N];
    for (o, v) in out.iter_mut().zip(a) {
        *o = v.as_f64().unwrap() as f32;
    }
    out
}

fn message_of(name: &str, f: &Value) -> Message {
    match name {
        "HEARTBEAT" => Message::Heartbeat(Heartbeat {
            custom_mode: u(f, "custom_mode") as u32,
            mav_type: u(f, "type") as u8,
            autopilot: u(f, "autopilot") as u8,
            base_mode: u(f, "base_mode") as u8,
            system_status: u(f, "system_status") as u8,
            mavlink_version: u(f, "mavlink_version") as u8,
        }),
        "COMMAND_LONG" => Message::CommandLong(CommandLong {
            param1: x(f, "param1"),
            param2: x(f, "param2"),
            param3: x(f, "param3"),
            param4: x(f, "param4"),
            param5: x(f, "param5"),
            param6: x(f, "param6"),
            param7: x(f, "param7"),
            command: u(f, "command") as u16,
            target_system: u(f, "target_system") as u8,
            target_component: u(f, "target_component") as u8,
            confirmation: u(f, "confirmation") as u8,
        }),
        "HIL_ACTUATOR_CONTROLS" => Message::HilActuatorControls(HilActuatorControls {
            time_usec: u(f, "time_usec"),
            flags: u(f, "flags"),
            controls: arr(f, "controls"),
            mode: u(f, "mode") as u8,
        }),
        "HIL_SENSOR" => Message::HilSensor(HilSensor {
            time_usec: u(f, "time_usec"),
            xacc: x(f, "xacc"),
            yacc: x(f, "yacc"),
            zacc: x(f, "zacc"),
            xgyro: x(f, "xgyro"),
            ygyro: x(f, "ygyro"),
            zgyro: x(f, "zgyro"),
            xmag: x(f, "xmag"),
            ymag: x(f, "ymag"),
            zmag: x(f, "zmag"),
            abs_pressure: x(f, "abs_pressure"),
            diff_pressure: x(f, "diff_pressure"),
            pressure_alt: x(f, "pressure_alt"),
            temperature: x(f, "temperature"),
            fields_updated: u(f, "fields_updated") as u32,
            id: u(f, "id") as u8,
        }),
        "HIL_GPS" => Message::HilGps(HilGps {
            time_usec: u(f, "time_usec"),
            lat: i(f, "lat") as i32,
            lon: i(f, "lon") as i32,
            alt: i(f, "alt") as i32,
            eph: u(f, "eph") as u16,
            epv: u(f, "epv") as u16,
            vel: u(f, "vel") as u16,
            vn: i(f, "vn") as i16,
            ve: i(f, "ve") as i16,
            vd: i(f, "vd") as i16,
            cog: u(f, "cog") as u16,
            fix_type: u(f, "fix_type") as u8,
            satellites_visible: u(f, "satellites_visible") as u8,
            id: u(f, "id") as u8,
            yaw: u(f, "yaw") as u16,
        }),
        "HIL_STATE_QUATERNION" => Message::HilStateQuaternion(HilStateQuaternion {
            time_usec: u(f, "time_usec"),
            attitude_quaternion: arr(f, "attitude_quaternion"),
            rollspeed: x(f, "rollspeed"),
            pitchspeed: x(f, "pitchspeed"),
            yawspeed: x(f, "yawspeed"),
            lat: i(f, "lat") as i32,
            lon: i(f, "lon") as i32,
            alt: i(f, "alt") as i32,
            vx: i(f, "vx") as i16,
            vy: i(f, "vy") as i16,
            vz: i(f, "vz") as i16,
            ind_airspeed: u(f, "ind_airspeed") as u16,
            true_airspeed: u(f, "true_airspeed") as u16,
            xacc: i(f, "xacc") as i16,
            yacc: i(f, "yacc") as i16,
            zacc: i(f, "zacc") as i16,
        }),
        other => panic!("golden vector of unknown message {other}"),
    }
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|k| u8::from_str_radix(&s[k..k + 2], 16).unwrap()).collect()
}

struct Vector {
    name: String,
    message: Message,
    sys_id: u8,
    comp_id: u8,
    seq: u8,
    v1: bool,
    crc_extra: u8,
    bytes: Vec<u8>,
}

fn vectors() -> Vec<Vector> {
    let doc: Value = serde_json::from_str(GOLDEN).unwrap();
    let vs = doc["vectors"].as_array().unwrap();
    vs.iter()
        .map(|v| Vector {
            name: v["name"].as_str().unwrap().to_string(),
            message: message_of(v["message"].as_str().unwrap(), &v["fields"]),
            sys_id: v["sys_id"].as_u64().unwrap() as u8,
            comp_id: v["comp_id"].as_u64().unwrap() as u8,
            seq: v["seq"].as_u64().unwrap() as u8,
            v1: v["mavlink1"].as_bool().unwrap(),
            crc_extra: v["crc_extra"].as_u64().unwrap() as u8,
            bytes: hex(v["hex"].as_str().unwrap()),
        })
        .collect()
}

#[test]
fn golden_covers_every_message_and_truncation() {
    let vs = vectors();
    let v2: Vec<_> = vs.iter().filter(|v| !v.v1).collect();
    for id in [0, 76, 93, 107, 113, 115] {
        assert!(v2.iter().any(|v| v.message.id() == id), "no golden vector for message id {id}");
    }
    // At least one vector per message whose frame is shorter than the full payload.
    let truncated = v2
        .iter()
        .filter(|v| {
            let (_, _, full) = message_info(v.message.id()).unwrap();
            v.bytes.len() < HEADER_LEN_V2 + full + CHECKSUM_LEN
        })
        .count();
    assert!(truncated >= 4, "only {truncated} golden vectors exercise payload truncation");
    // and our CRC_EXTRA table agrees with pymavlink's.
    for v in &vs {
        let (_, extra, _) = message_info(v.message.id()).unwrap();
        assert_eq!(extra, v.crc_extra, "{}: CRC_EXTRA", v.name);
    }
}

#[test]
fn encode_matches_pymavlink_byte_for_byte() {
    for v in vectors().iter().filter(|v| !v.v1) {
        let mut out = [0u8; MAX_FRAME_LEN];
        let mut sender = Sender::new(v.sys_id, v.comp_id);
        sender.set_next_seq(v.seq);
        let n = sender.encode(&v.message, &mut out).unwrap();
        assert_eq!(&out[..n], &v.bytes[..], "{}: frame differs from pymavlink's", v.name);
        assert_eq!(sender.next_seq(), v.seq.wrapping_add(1), "{}: sequence number", v.name);
    }
}

#[test]
fn decode_gives_back_the_values() {
    for v in vectors().iter().filter(|v| !v.v1) {
        let mut dec = Decoder::new();
        let mut got = Vec::new();
        dec.feed(&v.bytes, |ev| got.push(ev));
        assert_eq!(got.len(), 1, "{}: events {got:?}", v.name);
        let frame = got.pop().unwrap().unwrap_or_else(|e| panic!("{}: {e}", v.name));
        assert_eq!(frame.message, v.message, "{}", v.name);
        assert_eq!(
            (frame.header.seq, frame.header.sys_id, frame.header.comp_id),
            (v.seq, v.sys_id, v.comp_id),
            "{}",
            v.name
        );
        assert_eq!(dec.stats().garbage_bytes, 0, "{}", v.name);
    }
}

#[test]
fn mavlink1_frame_is_skipped_and_the_next_frame_decoded() {
    let vs = vectors();
    let v1 = vs.iter().find(|v| v.v1).expect("a MAVLink 1 golden vector");
    let after = vs.iter().find(|v| v.name == "hil_sensor_all_fields").unwrap();
    let mut stream = v1.bytes.clone();
    stream.extend_from_slice(&after.bytes);
    let mut dec = Decoder::new();
    let mut got = Vec::new();
    dec.feed(&stream, |ev| got.push(ev));
    assert_eq!(got.len(), 2, "{got:?}");
    assert_eq!(got[0], Err(Skipped::V1Frame { msg_id: 0, len: v1.bytes.len() }));
    assert_eq!(got[1].as_ref().unwrap().message, after.message);
    assert_eq!(dec.stats().garbage_bytes, 0);
}
