//! Sensor models: units, frames, noise statistics, determinism, HIL message filling.

use aeroplant_sitl::kinematics::{quat_from_euler, Euler, Geodetic};
use aeroplant_sitl::mavlink::fields_updated;
use aeroplant_sitl::sensors::*;

fn truth() -> SensorTruth {
    SensorTruth {
        specific_force_frd_m_s2: [0.3, -0.1, -9.7],
        rates_frd_rad_s: [0.01, 0.02, -0.03],
        quat_ned_frd: [1.0, 0.0, 0.0, 0.0],
        static_pressure_pa: 95_460.0,
        temperature_k: 284.9,
        pressure_altitude_m: 488.0,
        airspeed_m_s: 25.0,
        density_kg_m3: 1.167,
    }
}

fn quiet() -> SensorConfig {
    let z = SensorNoise { white_std: 0.0, bias_std: 0.0 };
    SensorConfig {
        accel_m_s2: z,
        gyro_rad_s: z,
        mag_gauss: z,
        baro_hpa: z,
        diff_pressure_hpa: z,
        ..SensorConfig::default()
    }
}

#[test]
fn noiseless_readings_are_the_truth_in_hil_units() {
    let mut s = Sensors::new(quiet());
    let t = truth();
    let r = s.sample(&t);
    assert_eq!(r.accel_frd_m_s2, t.specific_force_frd_m_s2);
    assert_eq!(r.gyro_frd_rad_s, t.rates_frd_rad_s);
    assert!((r.abs_pressure_hpa - 954.60).abs() < 1e-12);
    assert!((r.diff_pressure_hpa - 0.5 * 1.167 * 625.0 / 100.0).abs() < 1e-12);
    assert!((r.temperature_c - 11.75).abs() < 1e-12);
    assert_eq!(r.pressure_alt_m, 488.0);
    // level, heading north: body = NED field
    let f = MagField::default().ned_gauss();
    for (m, f) in r.mag_frd_gauss.iter().zip(f) {
        assert!((m - f).abs() < 1e-15);
    }
    let h = r.hil_sensor(4000, 0, fields_updated::ALL);
    assert_eq!((h.time_usec, h.id, h.fields_updated), (4000, 0, 0x1FFF));
    assert_eq!((h.xacc, h.zgyro, h.abs_pressure), (0.3f32, -0.03f32, 954.6f32));
}

#[test]
fn magnetometer_rotates_with_the_attitude() {
    let mut s = Sensors::new(quiet());
    let mut t = truth();
    // heading east: the field's north component appears along −y (body y points south)
    t.quat_ned_frd = quat_from_euler(Euler { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: std::f64::consts::FRAC_PI_2 });
    let r = s.sample(&t);
    let f = MagField::default().ned_gauss();
    assert!((r.mag_frd_gauss[0] - f[1]).abs() < 1e-12);
    assert!((r.mag_frd_gauss[1] + f[0]).abs() < 1e-12);
    assert!((r.mag_frd_gauss[2] - f[2]).abs() < 1e-12);
}

#[test]
fn default_field_is_the_stated_wmm_value() {
    let m = MagField::default();
    let [n, e, d] = m.ned_gauss();
    assert!(((n * n + e * e + d * d).sqrt() - m.intensity_gauss).abs() < 1e-12);
    assert!((e.atan2(n).to_degrees() - 3.547).abs() < 1e-9);
    assert!((d.atan2((n * n + e * e).sqrt()).to_degrees() - 63.520).abs() < 1e-9);
    // WMM2025 at Zürich: X ≈ 0.2152 gauss north, Z ≈ 0.4329 gauss down.
    assert!((n - 0.21523).abs() < 1e-4 && (d - 0.43290).abs() < 1e-4, "{n} {d}");
}

#[test]
fn trim_and_gravity_specific_force_agree() {
    let g = STANDARD_GRAVITY_M_S2;
    assert_eq!(trim_specific_force_frd(0.0, g), [0.0, 0.0, -g]);
    for theta in [-0.3, 0.05, 0.4] {
        let a = trim_specific_force_frd(theta, g);
        let b = gravity_specific_force_frd(quat_from_euler(Euler { roll_rad: 0.0, pitch_rad: theta, yaw_rad: 1.0 }), g);
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-14, "θ0 = {theta}: {a:?} vs {b:?}");
        }
    }
    // banked 90° right at rest: gravity along body +y, the accelerometer reads −g on y
    let b = gravity_specific_force_frd(
        quat_from_euler(Euler { roll_rad: std::f64::consts::FRAC_PI_2, pitch_rad: 0.0, yaw_rad: 0.0 }),
        g,
    );
    assert!((b[1] + g).abs() < 1e-12 && b[2].abs() < 1e-12);
    assert_eq!(plant_specific_force_frd([0.1, 0.2, 0.3], 0.0, g), [0.1, 0.2, 0.3 - g]);
}

#[test]
fn same_seed_same_stream_other_seed_other_stream() {
    let t = truth();
    let run = |cfg: SensorConfig| {
        let mut s = Sensors::new(cfg);
        (0..500).map(|_| s.sample(&t)).collect::<Vec<_>>()
    };
    let a = run(SensorConfig { seed: 42, ..SensorConfig::default() });
    let b = run(SensorConfig { seed: 42, ..SensorConfig::default() });
    assert!(a.iter().zip(&b).all(|(x, y)| x.accel_frd_m_s2.map(f64::to_bits) == y.accel_frd_m_s2.map(f64::to_bits)
        && x.gyro_frd_rad_s.map(f64::to_bits) == y.gyro_frd_rad_s.map(f64::to_bits)
        && x.mag_frd_gauss.map(f64::to_bits) == y.mag_frd_gauss.map(f64::to_bits)
        && x.abs_pressure_hpa.to_bits() == y.abs_pressure_hpa.to_bits()
        && x.diff_pressure_hpa.to_bits() == y.diff_pressure_hpa.to_bits()));
    let c = run(SensorConfig { seed: 43, ..SensorConfig::default() });
    assert!(a.iter().zip(&c).all(|(x, y)| x.accel_frd_m_s2 != y.accel_frd_m_s2));
    // One sensor's settings do not change another's samples.
    let mut cfg = SensorConfig { seed: 42, ..SensorConfig::default() };
    cfg.gyro_rad_s.white_std *= 10.0;
    let d = run(cfg);
    assert!(a
        .iter()
        .zip(&d)
        .all(|(x, y)| x.accel_frd_m_s2 == y.accel_frd_m_s2 && x.gyro_frd_rad_s != y.gyro_frd_rad_s));
    // The first accelerometer sample of seed 42, pinned: the stream must not change between
    // versions or platforms (ChaCha8 + libm), which keeps recorded runs reproducible.
    let first = a[0].accel_frd_m_s2;
    // [0.30049110365799026, -0.08318923243054731, -9.70399426340215]
    assert_eq!(first.map(f64::to_bits), [4599084786407755016, 13814030873456747943, 13845024518028117127], "{first:?}");
}

/// Sample mean within 4.5 σ/√n of truth + bias, sample standard deviation within
/// 4.5 σ/√(2n) of the configured σ (normal statistics), per axis.
#[test]
fn noise_statistics_match_the_configuration() {
    let cfg = SensorConfig { seed: 3, ..SensorConfig::default() };
    let mut s = Sensors::new(cfg);
    let (ba, bg, _, bb, _) = s.biases();
    let t = truth();
    let n = 40_000;
    let mut sum = [0.0; 4];
    let mut sq = [0.0; 4];
    for _ in 0..n {
        let r = s.sample(&t);
        let x = [
            r.accel_frd_m_s2[0] - t.specific_force_frd_m_s2[0] - ba[0],
            r.accel_frd_m_s2[2] - t.specific_force_frd_m_s2[2] - ba[2],
            r.gyro_frd_rad_s[1] - t.rates_frd_rad_s[1] - bg[1],
            r.abs_pressure_hpa - t.static_pressure_pa / 100.0 - bb,
        ];
        for k in 0..4 {
            sum[k] += x[k];
            sq[k] += x[k] * x[k];
        }
    }
    let sig = [cfg.accel_m_s2.white_std, cfg.accel_m_s2.white_std, cfg.gyro_rad_s.white_std, cfg.baro_hpa.white_std];
    let nf = n as f64;
    for k in 0..4 {
        let mean = sum[k] / nf;
        let std = (sq[k] / nf - mean * mean).sqrt();
        assert!(mean.abs() < 4.5 * sig[k] / nf.sqrt(), "axis {k}: mean {mean}");
        assert!((std - sig[k]).abs() < 4.5 * sig[k] / (2.0 * nf).sqrt(), "axis {k}: std {std} vs {}", sig[k]);
    }
    // the biases are non-zero draws of the stated size (none beyond 5 σ)
    assert!(ba.iter().all(|b| *b != 0.0 && b.abs() < 5.0 * cfg.accel_m_s2.bias_std));
    assert!(bg.iter().all(|b| *b != 0.0 && b.abs() < 5.0 * cfg.gyro_rad_s.bias_std));
}

#[test]
fn gps_fix_in_mavlink_units() {
    let mut s = Sensors::new(SensorConfig::default());
    let pos = Geodetic { lat_deg: 47.3977421, lon_deg: -8.5455949, alt_m: 488.1234 };
    let fix = s.gps(pos, [0.0, 12.5, -1.234]);
    assert_eq!((fix.lat_deg, fix.lon_deg, fix.alt_m), (pos.lat_deg, pos.lon_deg, pos.alt_m), "no GPS noise by default");
    let m = fix.hil_gps(1_000_000, 0);
    assert_eq!((m.lat, m.lon, m.alt), (473977421, -85455949, 488123));
    assert_eq!((m.vn, m.ve, m.vd, m.vel), (0, 1250, -123, 1250));
    assert_eq!(m.cog, 9000, "moving east");
    assert_eq!((m.eph, m.epv, m.fix_type, m.satellites_visible), (50, 80, 3, 16));
    // west-north-west: course 292.5°; saturation of the int16 fields at 400 m/s
    let m = GpsFix { vel_ned_m_s: [400.0 * 0.3826834, -400.0 * 0.9238795, 0.0], ..fix }.hil_gps(0, 1);
    assert_eq!((m.cog, m.vn, m.ve, m.vel, m.id), (29250, 15307, -32768, 40000, 1));
    // standing still: course unknown
    assert_eq!(GpsFix { vel_ned_m_s: [0.01, 0.02, 0.0], ..fix }.hil_gps(0, 0).cog, u16::MAX);
}

#[test]
fn gps_noise_is_seeded_and_of_the_configured_size() {
    let mut cfg = SensorConfig::default();
    cfg.gps.horizontal_std_m = 2.0;
    cfg.gps.vertical_std_m = 3.0;
    let pos = Geodetic { lat_deg: 10.0, lon_deg: 20.0, alt_m: 100.0 };
    let mut a = Sensors::new(cfg);
    let mut b = Sensors::new(cfg);
    let n = 20_000;
    let mut sq_alt = 0.0;
    for _ in 0..n {
        let (fa, fb) = (a.gps(pos, [0.0; 3]), b.gps(pos, [0.0; 3]));
        assert_eq!(fa, fb);
        sq_alt += (fa.alt_m - 100.0).powi(2);
    }
    let std = (sq_alt / n as f64).sqrt();
    assert!((std - 3.0).abs() < 4.5 * 3.0 / (2.0 * n as f64).sqrt(), "altitude noise σ {std}");
}

#[test]
fn ground_truth_in_hil_state_quaternion_units() {
    let g = GroundTruth {
        quat_ned_frd: [0.9238795325112867, 0.0, 0.0, 0.3826834323650898],
        rates_frd_rad_s: [0.01, -0.02, 0.35],
        position: Geodetic { lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 588.0 },
        vel_ned_m_s: [17.68, 17.68, -0.5],
        ias_m_s: 24.0,
        tas_m_s: 25.0,
        specific_force_frd_m_s2: [0.1, -3.3343, -STANDARD_GRAVITY_M_S2],
    };
    let m = g.hil_state_quaternion(987_654_321);
    assert_eq!((m.lat, m.lon, m.alt), (473977420, 85455940, 588000));
    assert_eq!((m.vx, m.vy, m.vz, m.ind_airspeed, m.true_airspeed), (1768, 1768, -50, 2400, 2500));
    assert_eq!((m.xacc, m.yacc, m.zacc), (10, -340, -1000));
    assert_eq!(m.attitude_quaternion, [0.9238795f32, 0.0, 0.0, 0.38268343]);
    assert_eq!(m.yawspeed, 0.35f32);
}
