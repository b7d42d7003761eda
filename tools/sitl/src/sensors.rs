//! The plant's truth turned into what an autopilot's sensors read: IMU (FRD), barometer,
//! differential pressure, magnetometer and a GPS fix, with seeded white noise and constant
//! biases, filled into MAVLink's `HIL_SENSOR` and `HIL_GPS`.
//!
//! # Frames and units
//!
//! Body axes FRD. The plant's sensor outputs (`<sensor>_fx|fy|fz`, `_p|q|r`) are already along
//! the case's body axes, which are FRD (x forward along the fuselage reference line, y to
//! starboard, z down), so they need no rotation. The specific force is a perturbation from
//! trim, linearised (a + φ_s × g0): the accelerometer's reading is the trim reading −g0 plus
//! it, with g0 = g (−sin θ0, 0, cos θ0) the trim gravity in body axes
//! ([`plant_specific_force_frd`]). A bridge that flies the nonlinear attitude of
//! [`crate::kinematics`] and wants the exact gravity term can use
//! [`gravity_specific_force_frd`] for the reading at rest in attitude q. Rates are body rates,
//! rad/s (rigid plus elastic rotation rates at the sensor).
//!
//! Units in [`SensorReadings`] are those of HIL_SENSOR: m/s², rad/s, gauss, hPa, °C, m. The
//! caller supplies static pressure, temperature and density (the main crate owns the
//! atmosphere); this module converts units and adds noise only.
//!
//! # Noise
//!
//! Each sensor has a constant bias (drawn once per axis from N(0, bias_std²)) and white noise
//! (N(0, white_std²) per sample). Each sensor draws from its own ChaCha8 stream of the same
//! seed, so the same seed gives the same sample stream on every platform, and one sensor's
//! settings do not change another's samples. Normal deviates by Box–Muller with libm's
//! pure-Rust functions. PX4 flags a sensor whose value repeats exactly for many samples as
//! stale, so the defaults are never zero for the IMU and magnetometer.
//!
//! Defaults ([`SensorConfig::default`]), for the IMU a current consumer MEMS part (ICM-42688-P
//! datasheet: accelerometer 70 µg/√Hz, gyroscope 0.0028 °/s/√Hz) at 250 Hz, per-sample
//! σ = density × √(125 Hz), the Nyquist bandwidth:
//!
//! | sensor | white σ | bias σ |
//! |---|---|---|
//! | accelerometer | 0.0077 m/s² | 0.02 m/s² (2 mg, after calibration) |
//! | gyroscope | 5.5·10⁻⁴ rad/s | 0.002 rad/s (0.11 °/s) |
//! | magnetometer | 0.002 gauss | 0.005 gauss (hard iron after calibration) |
//! | barometer | 0.012 hPa (MS5611 at OSR 4096) | 0.1 hPa |
//! | differential pressure | 0.01 hPa (1 Pa) | 0 (PX4 and ArduPilot zero the pitot offset at boot; SITL skips that) |
//!
//! # Magnetic field
//!
//! [`MagField`] is a constant NED field from declination D, inclination I and total intensity
//! F: (F cos I cos D, F cos I sin D, F sin I). The default is WMM2025 at PX4's default SITL
//! home (Zürich, 47.397742 N, 8.545594 E, 488 m) at epoch 2026.0: D = 3.547°, I = 63.520°,
//! F = 0.48364 gauss (computed with pygeomag 1.1.0's WMM2025 coefficients). Both autopilots
//! check the measured field against their own world magnetic model at the GPS position, so a
//! different home needs its own field (the NOAA WMM calculator gives D, I, F).
//!
//! # GPS
//!
//! [`GpsFix::hil_gps`] fills HIL_GPS: degE7, mm, cm/s (saturated to the field's range), course
//! over ground in cdeg (65535 below 0.1 m/s ground speed, where it is undefined), eph/epv in
//! cm (PX4 reads them as metres × 100), fix type 3, the configured satellite count. GPS noise
//! is not white in reality (it wanders over tens of seconds), so the default adds none.

use crate::kinematics::{rotation_ned_from_frd, Geodetic};
use crate::mavlink::{HilGps, HilSensor, HilStateQuaternion};
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;
use rand_core::{RngCore, SeedableRng};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s² (for the helpers' defaults; the plant's own g is passed in).
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// The accelerometer's trim reading −g0 = g (sin θ0, 0, −cos θ0), FRD, m/s².
pub fn trim_specific_force_frd(theta0_rad: f64, g_m_s2: f64) -> [f64; 3] {
    [g_m_s2 * theta0_rad.sin(), 0.0, -g_m_s2 * theta0_rad.cos()]
}

/// The accelerometer's reading from the plant's specific-force perturbation output
/// (`<sensor>_fx|fy|fz`, FRD): the trim reading plus the perturbation.
pub fn plant_specific_force_frd(delta_frd_m_s2: [f64; 3], theta0_rad: f64, g_m_s2: f64) -> [f64; 3] {
    let t = trim_specific_force_frd(theta0_rad, g_m_s2);
    [t[0] + delta_frd_m_s2[0], t[1] + delta_frd_m_s2[1], t[2] + delta_frd_m_s2[2]]
}

/// What an accelerometer at rest reads in attitude `quat_ned_frd`: −Rᵀ (0, 0, g), FRD, m/s².
pub fn gravity_specific_force_frd(quat_ned_frd: [f64; 4], g_m_s2: f64) -> [f64; 3] {
    let f = rotation_ned_from_frd(quat_ned_frd).transpose() * Vector3::new(0.0, 0.0, -g_m_s2);
    [f.x, f.y, f.z]
}

/// White noise and constant bias of one sensor, in the sensor's units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Per-sample standard deviation of the white noise.
    pub white_std: f64,
    /// Standard deviation of the constant bias (drawn once per axis).
    pub bias_std: f64,
}

/// A constant magnetic field, from declination, inclination and intensity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MagField {
    /// Declination D (east of true north positive), deg.
    pub declination_deg: f64,
    /// Inclination I (down positive), deg.
    pub inclination_deg: f64,
    /// Total intensity F, gauss.
    pub intensity_gauss: f64,
}

impl Default for MagField {
    /// WMM2025 at PX4's default SITL home, epoch 2026.0 (see the module documentation).
    fn default() -> Self {
        Self { declination_deg: 3.547, inclination_deg: 63.520, intensity_gauss: 0.48364 }
    }
}

impl MagField {
    /// The field along NED, gauss.
    pub fn ned_gauss(&self) -> [f64; 3] {
        let (sd, cd) = self.declination_deg.to_radians().sin_cos();
        let (si, ci) = self.inclination_deg.to_radians().sin_cos();
        let h = self.intensity_gauss * ci;
        [h * cd, h * sd, self.intensity_gauss * si]
    }
}

/// GPS settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsConfig {
    /// Horizontal accuracy reported, m.
    pub eph_m: f64,
    /// Vertical accuracy reported, m.
    pub epv_m: f64,
    /// Satellites reported.
    pub satellites: u8,
    /// White noise on the north and east position, m (default 0).
    pub horizontal_std_m: f64,
    /// White noise on the altitude, m (default 0).
    pub vertical_std_m: f64,
    /// White noise on each velocity component, m/s (default 0).
    pub velocity_std_m_s: f64,
}

impl Default for GpsConfig {
    fn default() -> Self {
        Self {
            eph_m: 0.5,
            epv_m: 0.8,
            satellites: 16,
            horizontal_std_m: 0.0,
            vertical_std_m: 0.0,
            velocity_std_m_s: 0.0,
        }
    }
}

/// All sensor settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorConfig {
    /// Seed of every noise stream.
    pub seed: u64,
    /// Accelerometer, m/s².
    pub accel_m_s2: SensorNoise,
    /// Gyroscope, rad/s.
    pub gyro_rad_s: SensorNoise,
    /// Magnetometer, gauss.
    pub mag_gauss: SensorNoise,
    /// Barometer, hPa.
    pub baro_hpa: SensorNoise,
    /// Differential pressure, hPa.
    pub diff_pressure_hpa: SensorNoise,
    /// Earth's field.
    pub mag_field: MagField,
    /// GPS.
    pub gps: GpsConfig,
}

impl Default for SensorConfig {
    /// The defaults of the module documentation, seed 0.
    fn default() -> Self {
        Self {
            seed: 0,
            accel_m_s2: SensorNoise { white_std: 0.0077, bias_std: 0.02 },
            gyro_rad_s: SensorNoise { white_std: 5.5e-4, bias_std: 0.002 },
            mag_gauss: SensorNoise { white_std: 0.002, bias_std: 0.005 },
            baro_hpa: SensorNoise { white_std: 0.012, bias_std: 0.1 },
            diff_pressure_hpa: SensorNoise { white_std: 0.01, bias_std: 0.0 },
            mag_field: MagField::default(),
            gps: GpsConfig::default(),
        }
    }
}

/// Normal deviates from one ChaCha8 stream (Box–Muller, both deviates used).
#[derive(Debug, Clone)]
struct Normal {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Normal {
    fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng, spare: None }
    }

    /// Uniform in (0, 1].
    fn uniform(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = libm::sqrt(-2.0 * libm::log(self.uniform()));
        let t = 2.0 * std::f64::consts::PI * self.uniform();
        self.spare = Some(r * libm::sin(t));
        r * libm::cos(t)
    }
}

/// One noisy sensor of `N` axes.
#[derive(Debug, Clone)]
struct Channel<const N: usize> {
    normal: Normal,
    bias: [f64; N],
    white_std: f64,
}

impl<const N: usize> Channel<N> {
    fn new(seed: u64, stream: u64, noise: SensorNoise) -> Self {
        let mut normal = Normal::new(seed, stream);
        let mut bias = [0.0; N];
        for b in &mut bias {
            *b = noise.bias_std * normal.sample();
        }
        Self { normal, bias, white_std: noise.white_std }
    }

    fn read(&mut self, truth: [f64; N]) -> [f64; N] {
        let mut out = truth;
        for (o, b) in out.iter_mut().zip(&self.bias) {
            *o += b + self.white_std * self.normal.sample();
        }
        out
    }
}

/// The truth one sensor sample is made from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorTruth {
    /// Specific force at the IMU, FRD, m/s² (e.g. [`plant_specific_force_frd`]).
    pub specific_force_frd_m_s2: [f64; 3],
    /// Body rates at the IMU, FRD, rad/s.
    pub rates_frd_rad_s: [f64; 3],
    /// Attitude [w, x, y, z], body → NED (for the magnetometer).
    pub quat_ned_frd: [f64; 4],
    /// Static pressure, Pa (from the caller's atmosphere).
    pub static_pressure_pa: f64,
    /// Static temperature, K.
    pub temperature_k: f64,
    /// Pressure altitude, m (from the caller's atmosphere; PX4 computes its own from pressure).
    pub pressure_altitude_m: f64,
    /// True airspeed, m/s.
    pub airspeed_m_s: f64,
    /// Air density, kg/m³.
    pub density_kg_m3: f64,
}

/// One sample of every HIL_SENSOR quantity, in HIL_SENSOR's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReadings {
    /// Accelerometer, FRD, m/s².
    pub accel_frd_m_s2: [f64; 3],
    /// Gyroscope, FRD, rad/s.
    pub gyro_frd_rad_s: [f64; 3],
    /// Magnetometer, FRD, gauss.
    pub mag_frd_gauss: [f64; 3],
    /// Static pressure, hPa.
    pub abs_pressure_hpa: f64,
    /// Differential pressure ½ ρ V², hPa.
    pub diff_pressure_hpa: f64,
    /// Pressure altitude, m (no noise added).
    pub pressure_alt_m: f64,
    /// Temperature, °C.
    pub temperature_c: f64,
}

impl SensorReadings {
    /// HIL_SENSOR of these readings; `fields` is the fields_updated bitmap (e.g.
    /// [`crate::mavlink::fields_updated::ALL`], or ACCEL | GYRO on samples without a new baro/mag value).
    pub fn hil_sensor(&self, time_usec: u64, id: u8, fields: u32) -> HilSensor {
        let a = self.accel_frd_m_s2.map(|x| x as f32);
        let w = self.gyro_frd_rad_s.map(|x| x as f32);
        let m = self.mag_frd_gauss.map(|x| x as f32);
        HilSensor {
            time_usec,
            xacc: a[0],
            yacc: a[1],
            zacc: a[2],
            xgyro: w[0],
            ygyro: w[1],
            zgyro: w[2],
            xmag: m[0],
            ymag: m[1],
            zmag: m[2],
            abs_pressure: self.abs_pressure_hpa as f32,
            diff_pressure: self.diff_pressure_hpa as f32,
            pressure_alt: self.pressure_alt_m as f32,
            temperature: self.temperature_c as f32,
            fields_updated: fields,
            id,
        }
    }
}

/// The sensor models of one vehicle (see the module documentation).
#[derive(Debug, Clone)]
pub struct Sensors {
    config: SensorConfig,
    accel: Channel<3>,
    gyro: Channel<3>,
    mag: Channel<3>,
    baro: Channel<1>,
    diff: Channel<1>,
    gps_pos: Channel<3>,
    gps_vel: Channel<3>,
}

/// Stream ids of the sensors (part of the reproducibility contract: do not renumber).
mod stream {
    pub const ACCEL: u64 = 1;
    pub const GYRO: u64 = 2;
    pub const MAG: u64 = 3;
    pub const BARO: u64 = 4;
    pub const DIFF: u64 = 5;
    pub const GPS_POS: u64 = 6;
    pub const GPS_VEL: u64 = 7;
}

impl Sensors {
    /// Sensors with `config`; the biases are drawn here.
    pub fn new(config: SensorConfig) -> Self {
        let s = config.seed;
        let g = config.gps;
        Self {
            accel: Channel::new(s, stream::ACCEL, config.accel_m_s2),
            gyro: Channel::new(s, stream::GYRO, config.gyro_rad_s),
            mag: Channel::new(s, stream::MAG, config.mag_gauss),
            baro: Channel::new(s, stream::BARO, config.baro_hpa),
            diff: Channel::new(s, stream::DIFF, config.diff_pressure_hpa),
            gps_pos: Channel::new(s, stream::GPS_POS, SensorNoise { white_std: 1.0, bias_std: 0.0 }),
            gps_vel: Channel::new(s, stream::GPS_VEL, SensorNoise { white_std: g.velocity_std_m_s, bias_std: 0.0 }),
            config,
        }
    }

    /// The settings.
    pub fn config(&self) -> &SensorConfig {
        &self.config
    }

    /// The biases drawn at construction: accelerometer (m/s²), gyroscope (rad/s),
    /// magnetometer (gauss), barometer (hPa), differential pressure (hPa).
    pub fn biases(&self) -> ([f64; 3], [f64; 3], [f64; 3], f64, f64) {
        (self.accel.bias, self.gyro.bias, self.mag.bias, self.baro.bias[0], self.diff.bias[0])
    }

    /// One sample of every HIL_SENSOR quantity.
    pub fn sample(&mut self, t: &SensorTruth) -> SensorReadings {
        let field_ned = Vector3::from(self.config.mag_field.ned_gauss());
        let b = rotation_ned_from_frd(t.quat_ned_frd).transpose() * field_ned;
        let q_pa = 0.5 * t.density_kg_m3 * t.airspeed_m_s * t.airspeed_m_s;
        SensorReadings {
            accel_frd_m_s2: self.accel.read(t.specific_force_frd_m_s2),
            gyro_frd_rad_s: self.gyro.read(t.rates_frd_rad_s),
            mag_frd_gauss: self.mag.read([b.x, b.y, b.z]),
            abs_pressure_hpa: self.baro.read([t.static_pressure_pa / 100.0])[0],
            diff_pressure_hpa: self.diff.read([q_pa / 100.0])[0],
            pressure_alt_m: t.pressure_altitude_m,
            temperature_c: t.temperature_k - 273.15,
        }
    }

    /// A GPS fix at `pos` moving at `vel_ned_m_s`, with the configured noise.
    pub fn gps(&mut self, pos: Geodetic, vel_ned_m_s: [f64; 3]) -> GpsFix {
        let g = self.config.gps;
        let n = self.gps_pos.read([0.0; 3]);
        let dlat_deg =
            (g.horizontal_std_m * n[0] / crate::kinematics::meridian_radius_m(pos.lat_deg.to_radians())).to_degrees();
        let dlon_deg = (g.horizontal_std_m * n[1]
            / (crate::kinematics::prime_vertical_radius_m(pos.lat_deg.to_radians()) * pos.lat_deg.to_radians().cos()))
        .to_degrees();
        GpsFix {
            lat_deg: pos.lat_deg + dlat_deg,
            lon_deg: pos.lon_deg + dlon_deg,
            alt_m: pos.alt_m + g.vertical_std_m * n[2],
            vel_ned_m_s: self.gps_vel.read(vel_ned_m_s),
            eph_m: g.eph_m,
            epv_m: g.epv_m,
            satellites: g.satellites,
        }
    }
}

/// One GPS fix, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Longitude, deg.
    pub lon_deg: f64,
    /// Altitude, m.
    pub alt_m: f64,
    /// Velocity over ground, NED, m/s.
    pub vel_ned_m_s: [f64; 3],
    /// Horizontal accuracy, m.
    pub eph_m: f64,
    /// Vertical accuracy, m.
    pub epv_m: f64,
    /// Satellites.
    pub satellites: u8,
}

fn sat_i16(x: f64) -> i16 {
    x.round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

fn sat_u16_known(x: f64) -> u16 {
    // 65535 means "unknown" in HIL_GPS.
    x.round().clamp(0.0, 65534.0) as u16
}

impl GpsFix {
    /// HIL_GPS of this fix (3D fix, instance `id`; yaw not available).
    pub fn hil_gps(&self, time_usec: u64, id: u8) -> HilGps {
        let [vn, ve, vd] = self.vel_ned_m_s;
        let ground = (vn * vn + ve * ve).sqrt();
        let cog = if ground < 0.1 {
            u16::MAX
        } else {
            let deg = ve.atan2(vn).to_degrees().rem_euclid(360.0);
            ((deg * 100.0).round() as u32 % 36000) as u16
        };
        HilGps {
            time_usec,
            lat: (self.lat_deg * 1e7).round() as i32,
            lon: (self.lon_deg * 1e7).round() as i32,
            alt: (self.alt_m * 1e3).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32,
            eph: sat_u16_known(self.eph_m * 100.0),
            epv: sat_u16_known(self.epv_m * 100.0),
            vel: sat_u16_known(ground * 100.0),
            vn: sat_i16(vn * 100.0),
            ve: sat_i16(ve * 100.0),
            vd: sat_i16(vd * 100.0),
            cog,
            fix_type: 3,
            satellites_visible: self.satellites,
            id,
            yaw: 0,
        }
    }
}

/// The ground truth PX4 asks for (HIL_STATE_QUATERNION): attitude, body rates, position,
/// velocity over ground, airspeeds and the specific force (in mG, as the message has it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruth {
    /// Attitude [w, x, y, z], body → NED.
    pub quat_ned_frd: [f64; 4],
    /// Body rates, FRD, rad/s.
    pub rates_frd_rad_s: [f64; 3],
    /// Position.
    pub position: Geodetic,
    /// Velocity over ground, NED, m/s.
    pub vel_ned_m_s: [f64; 3],
    /// Indicated airspeed, m/s.
    pub ias_m_s: f64,
    /// True airspeed, m/s.
    pub tas_m_s: f64,
    /// Specific force, FRD, m/s².
    pub specific_force_frd_m_s2: [f64; 3],
}

impl GroundTruth {
    /// HIL_STATE_QUATERNION of this state (integer fields rounded and saturated).
    pub fn hil_state_quaternion(&self, time_usec: u64) -> HilStateQuaternion {
        let q = self.quat_ned_frd.map(|x| x as f32);
        let v = self.vel_ned_m_s.map(|x| sat_i16(x * 100.0));
        let a = self.specific_force_frd_m_s2.map(|x| sat_i16(x / STANDARD_GRAVITY_M_S2 * 1000.0));
        HilStateQuaternion {
            time_usec,
            attitude_quaternion: q,
            rollspeed: self.rates_frd_rad_s[0] as f32,
            pitchspeed: self.rates_frd_rad_s[1] as f32,
            yawspeed: self.rates_frd_rad_s[2] as f32,
            lat: (self.position.lat_deg * 1e7).round() as i32,
            lon: (self.position.lon_deg * 1e7).round() as i32,
            alt: (self.position.alt_m * 1e3).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32,
            vx: v[0],
            vy: v[1],
            vz: v[2],
            ind_airspeed: sat_u16_known(self.ias_m_s * 100.0),
            true_airspeed: sat_u16_known(self.tas_m_s * 100.0),
            xacc: a[0],
            yacc: a[1],
            zacc: a[2],
        }
    }
}

/// Whether a HIL_SENSOR bitmap carries every bit PX4 needs for `group`
/// (one of the [`crate::mavlink::fields_updated`] groups).
pub fn has_group(fields: u32, group: u32) -> bool {
    fields & group == group
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::fields_updated;

    #[test]
    fn box_muller_uniform_is_in_the_open_closed_unit_interval() {
        let mut n = Normal::new(1, 1);
        for _ in 0..100_000 {
            let u = n.uniform();
            assert!(u > 0.0 && u <= 1.0);
        }
        assert!(has_group(fields_updated::ALL, fields_updated::BARO));
    }
}
