//! The per-step paths do not allocate: MAVLink encode and decode, the sensor models, the
//! kinematics, the surface map and (into a reused buffer) the ArduPilot JSON reply. One test
//! in this binary, because the counting allocator is global.

use aeroplant_sitl::ardupilot::{JsonImu, JsonState, ServoPacket};
use aeroplant_sitl::kinematics::{Euler, Home, Kinematics};
use aeroplant_sitl::mapping::{Mapping, MappingTable};
use aeroplant_sitl::mavlink::*;
use aeroplant_sitl::sensors::{SensorConfig, SensorTruth, Sensors};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn per_step_paths_do_not_allocate() {
    let table: MappingTable = serde_json::from_str(
        r#"{"input":"pwm","surface":[{"name":"a","min_rad":-0.3,"max_rad":0.3,"mix":[{"channel":0,"gain_rad":0.3}]}]}"#,
    )
    .unwrap();
    let map = Mapping::new(table, None).unwrap();
    let mut sensors = Sensors::new(SensorConfig::default());
    let mut kin = Kinematics::new(Euler { roll_rad: 0.1, pitch_rad: 0.05, yaw_rad: 1.0 }, [0.0; 3]);
    let mut sender = Sender::new(1, 200);
    let mut decoder = Decoder::new();
    let mut frame = [0u8; MAX_FRAME_LEN];
    let mut json = Vec::with_capacity(1024);
    let mut servo = [0u8; 40];
    ServoPacket { frame_rate_hz: 400, frame_count: 1, channels: 16, pwm_us: [1500; 32] }.write(&mut servo).unwrap();
    let mut deflections = [0.0; 1];
    let mut decoded = 0;

    let before = ALLOCS.load(Ordering::Relaxed);
    for k in 0..1000u64 {
        let o = kin.step([25.0, 0.0, 1.0], [0.01, 0.02, 0.05], 0.004);
        let truth = SensorTruth {
            specific_force_frd_m_s2: [0.1, 0.0, -9.8],
            rates_frd_rad_s: [0.01, 0.02, 0.05],
            quat_ned_frd: o.quat_ned_frd,
            static_pressure_pa: 95_000.0,
            temperature_k: 285.0,
            pressure_altitude_m: 500.0,
            airspeed_m_s: 25.0,
            density_kg_m3: 1.15,
        };
        let r = sensors.sample(&truth);
        let n = sender.encode(&Message::HilSensor(r.hil_sensor(4000 * k, 0, fields_updated::ALL)), &mut frame).unwrap();
        decoder.feed(&frame[..n], |ev| decoded += ev.is_ok() as usize);
        let fix = sensors.gps(Home::PX4_DEFAULT.geodetic(o.pos_ned_m), o.vel_ned_m_s);
        let n = sender.encode(&Message::HilGps(fix.hil_gps(4000 * k, 0)), &mut frame).unwrap();
        decoder.feed(&frame[..n], |ev| decoded += ev.is_ok() as usize);
        let p = ServoPacket::parse(&servo).unwrap();
        map.map_pwm(p.pwm(), &mut deflections).unwrap();
        map.map_px4(&[0.0; 16], &mut deflections).ok();
        json.clear();
        JsonState {
            timestamp: 0.004 * k as f64,
            imu: JsonImu { gyro: r.gyro_frd_rad_s, accel_body: r.accel_frd_m_s2 },
            position: o.pos_ned_m,
            quaternion: o.quat_ned_frd,
            velocity: o.vel_ned_m_s,
            airspeed: Some(25.0),
            velocity_wind: None,
            rng_1: None,
            no_time_sync: None,
            no_lockstep: None,
        }
        .write_frame(&mut json)
        .unwrap();
    }
    let allocs = ALLOCS.load(Ordering::Relaxed) - before;
    assert_eq!(decoded, 2000);
    assert_eq!(allocs, 0, "{allocs} allocations in 1000 steps");
}
