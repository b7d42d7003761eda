//! The streaming decoder on hostile input: random bytes, garbage between frames, arbitrary
//! chunking, corrupted frames, unknown ids, signed frames, longer payloads.

use aeroplant_sitl::mavlink::*;
use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};

fn sample_messages() -> Vec<Message> {
    let mut v = Vec::new();
    for k in 0..40u32 {
        let t = 4000 * k as u64;
        v.push(match k % 5 {
            0 => Message::HilSensor(HilSensor {
                time_usec: t,
                xacc: 0.1 * k as f32,
                zacc: -9.81,
                ygyro: 0.01,
                abs_pressure: 1013.0,
                temperature: 15.0,
                fields_updated: fields_updated::ALL,
                ..Default::default()
            }),
            1 => Message::HilActuatorControls(HilActuatorControls {
                time_usec: t,
                flags: 1,
                controls: [0.25; 16],
                mode: 129,
            }),
            2 => Message::HilGps(HilGps {
                time_usec: t,
                lat: 473977420,
                lon: 85455940,
                fix_type: 3,
                ..Default::default()
            }),
            3 => Message::Heartbeat(Heartbeat { autopilot: 12, mavlink_version: 3, ..Default::default() }),
            _ => {
                Message::CommandLong(CommandLong { command: 511, param1: 115.0, param2: 5000.0, ..Default::default() })
            }
        });
    }
    v
}

fn encode_all(msgs: &[Message]) -> Vec<Vec<u8>> {
    let mut s = Sender::new(1, 1);
    msgs.iter()
        .map(|m| {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let n = s.encode(m, &mut buf).unwrap();
            buf[..n].to_vec()
        })
        .collect()
}

fn decode_chunked(stream: &[u8], rng: &mut ChaCha8Rng) -> (Vec<Message>, DecoderStats) {
    let mut dec = Decoder::new();
    let mut out = Vec::new();
    let mut at = 0;
    while at < stream.len() {
        let n = 1 + (rng.next_u32() as usize % 64).min(stream.len() - at - 1);
        dec.feed(&stream[at..at + n], |ev| {
            if let Ok(f) = ev {
                out.push(f.message)
            }
        });
        at += n;
    }
    (out, dec.stats())
}

#[test]
fn random_bytes_never_panic_and_yield_nothing_valid_by_chance() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut dec = Decoder::new();
    let mut buf = vec![0u8; 1 << 20];
    // Bias towards start markers so that the header paths are exercised, not only the scan.
    rng.fill_bytes(&mut buf);
    for b in buf.iter_mut() {
        if *b < 16 {
            *b = STX_V2;
        } else if *b < 20 {
            *b = STX_V1;
        }
    }
    let mut messages = 0;
    let mut events = 0;
    for chunk in buf.chunks(1000) {
        dec.feed(chunk, |ev| {
            events += 1;
            if ev.is_ok() {
                messages += 1;
            }
        });
    }
    let s = dec.stats();
    // MAVLink 1 markers followed by one of our ids reach the checksum check (4/256 × 6/256 of
    // the bytes: about 390 in 2^20); demand a third of that.
    assert!(s.bad_crc > 130, "the checksum path was not exercised: {s:?}");
    assert_eq!(events as u64, s.bad_crc + s.unknown + s.v1_frames + s.messages);
    // A random frame of a known id passes the 16-bit CRC with probability 2^-16 per candidate;
    // allow three times the expectation (+1).
    let candidates = s.bad_crc + s.messages;
    assert!(messages as u64 <= 3 * candidates / 65536 + 1, "{messages} messages from noise out of {candidates}");
    assert!(s.garbage_bytes > 0);
}

#[test]
fn every_prefix_of_a_frame_and_its_corruptions_are_safe() {
    let frames = encode_all(&sample_messages()[..5]);
    for f in &frames {
        for cut in 0..f.len() {
            let mut dec = Decoder::new();
            let mut n = 0;
            dec.feed(&f[..cut], |_| n += 1);
            assert_eq!(n, 0, "a {cut}-byte prefix produced an event");
        }
        for k in 0..f.len() {
            for bit in 0..8 {
                let mut g = f.clone();
                g[k] ^= 1 << bit;
                let mut dec = Decoder::new();
                let mut ok = 0;
                dec.feed(&g, |ev| ok += ev.is_ok() as usize);
                // The flip of any bit covered by the checksum must be caught; only a flipped STX
                // that lands on the other marker could still yield something, and it does not.
                assert_eq!(ok, 0, "byte {k} bit {bit} flipped still decoded");
            }
        }
    }
}

#[test]
fn garbage_between_frames_and_any_chunking_recover_every_frame() {
    let msgs = sample_messages();
    let frames = encode_all(&msgs);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut stream = Vec::new();
    for f in &frames {
        let n = rng.next_u32() % 40;
        for _ in 0..n {
            // garbage includes start markers
            let b = rng.next_u32() as u8;
            stream.push(if b < 24 { STX_V2 } else { b });
        }
        stream.extend_from_slice(f);
    }
    let (got, stats) = decode_chunked(&stream, &mut rng);
    assert_eq!(got, msgs, "garbage lost or reordered frames: {stats:?}");
    assert!(stats.garbage_bytes > 0);
}

#[test]
fn a_corrupted_frame_is_dropped_and_its_neighbours_kept() {
    let msgs = sample_messages();
    let frames = encode_all(&msgs[..3]);
    let mut stream = frames[0].clone();
    let mut bad = frames[1].clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x5A;
    stream.extend_from_slice(&bad);
    stream.extend_from_slice(&frames[2]);
    let mut dec = Decoder::new();
    let mut got = Vec::new();
    let mut bad_crc = 0;
    dec.feed(&stream, |ev| match ev {
        Ok(f) => got.push(f.message),
        Err(Skipped::BadCrc { msg_id, .. }) => {
            assert_eq!(msg_id, msgs[1].id());
            bad_crc += 1
        }
        Err(e) => panic!("{e}"),
    });
    assert_eq!(got, vec![msgs[0], msgs[2]]);
    assert_eq!(bad_crc, 1);
}

#[test]
fn unknown_ids_and_signed_frames() {
    let msgs = sample_messages();
    let frames = encode_all(&msgs[..2]);
    // An unknown id (ATTITUDE, 30, with a made-up 28-byte payload): checksum not checkable.
    let mut unknown = vec![STX_V2, 28, 0, 0, 9, 1, 1, 30, 0, 0];
    unknown.extend((0..28u8).map(|k| k.wrapping_mul(37)));
    let crc = crc16(&unknown[1..]);
    unknown.extend_from_slice(&crc.to_le_bytes());
    // A signed copy of frames[1]: flag set, checksum recomputed, 13 signature bytes appended.
    let mut signed = frames[1].clone();
    signed[2] = INCOMPAT_FLAG_SIGNED;
    let plen = signed[1] as usize;
    let (_, extra, _) = message_info(msgs[1].id()).unwrap();
    let crc = crc_accumulate(extra, crc16(&signed[1..HEADER_LEN_V2 + plen]));
    signed.truncate(HEADER_LEN_V2 + plen);
    signed.extend_from_slice(&crc.to_le_bytes());
    signed.extend_from_slice(&[0xAB; SIGNATURE_LEN]);

    let mut stream = frames[0].clone();
    stream.extend_from_slice(&unknown);
    stream.extend_from_slice(&signed);
    stream.extend_from_slice(&frames[0]);
    let mut dec = Decoder::new();
    let mut events = Vec::new();
    dec.feed(&stream, |ev| events.push(ev));
    assert_eq!(events.len(), 4, "{events:?}");
    assert_eq!(events[0].as_ref().unwrap().message, msgs[0]);
    assert_eq!(events[1], Err(Skipped::UnknownMessage { msg_id: 30, len: unknown.len() }));
    let s = events[2].as_ref().unwrap();
    assert_eq!((s.message, s.header.incompat_flags), (msgs[1], INCOMPAT_FLAG_SIGNED));
    assert_eq!(events[3].as_ref().unwrap().message, msgs[0]);
    assert_eq!(dec.stats().garbage_bytes, 0);
}

#[test]
fn longer_payload_of_a_newer_dialect_is_read_up_to_our_fields() {
    // HIL_GPS with 4 more bytes than we define (a later extension): the checksum covers them.
    let m = HilGps { lat: 1, lon: 2, alt: 3, yaw: 36000, id: 2, ..Default::default() };
    let mut payload = [0u8; 255];
    let n = Message::HilGps(m).write_payload(&mut payload);
    assert_eq!(n, HilGps::LEN);
    payload[n..n + 4].copy_from_slice(&[1, 2, 3, 4]);
    let plen = n + 4;
    let mut f = vec![STX_V2, plen as u8, 0, 0, 0, 1, 1, MSG_ID_HIL_GPS as u8, 0, 0];
    f.extend_from_slice(&payload[..plen]);
    let crc = crc_accumulate(HilGps::CRC_EXTRA, crc16(&f[1..]));
    f.extend_from_slice(&crc.to_le_bytes());
    let mut dec = Decoder::new();
    let mut got = Vec::new();
    dec.feed(&f, |ev| got.push(ev));
    assert_eq!(
        got,
        vec![Ok(Frame {
            header: Header { sys_id: 1, comp_id: 1, msg_id: 113, ..Default::default() },
            message: Message::HilGps(m)
        })]
    );
}

#[test]
fn sequence_wraps_and_a_small_buffer_is_an_error() {
    let mut s = Sender::new(1, 1);
    s.set_next_seq(255);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let m = Message::Heartbeat(Heartbeat::default());
    s.encode(&m, &mut buf).unwrap();
    assert_eq!(buf[4], 255);
    assert_eq!(s.next_seq(), 0);
    let full = Message::HilSensor(HilSensor { id: 1, ..Default::default() });
    let mut small = [0u8; 20];
    let err = s.encode(&full, &mut small).unwrap_err();
    assert_eq!(err, EncodeError::BufferTooSmall { message: "HIL_SENSOR", needed: 77, available: 20 });
    assert_eq!(err.to_string(), "MAVLink HIL_SENSOR: frame needs 77 bytes, the buffer has 20");
    assert_eq!(s.next_seq(), 0, "a failed encode must not consume a sequence number");
}

#[test]
fn crc_matches_the_catalogue_check_value() {
    // CRC-16/MCRF4XX of "123456789" is 0x6F91 (the CRC catalogue's check value).
    assert_eq!(crc16(b"123456789"), 0x6F91);
}
