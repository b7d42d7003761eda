//! Nonlinear rigid-body kinematics over a flat-earth NED frame about a home point, and the
//! geodetic position of a NED offset.
//!
//! # Frames and units
//!
//! Body axes FRD (x forward, y starboard, z down); earth axes NED with the origin at home. The
//! attitude is the unit quaternion q = [w, x, y, z] with v_ned = R(q) v_frd; Euler angles are
//! the aerospace 3-2-1 sequence (yaw ψ about down, then pitch θ, then roll φ), rad. Velocities
//! in m/s, rates in rad/s, positions in m, latitude and longitude in degrees (f64), altitude in
//! m above the home's reference (positive up).
//!
//! # Integration scheme
//!
//! [`Kinematics::step`] takes the body velocity v_b and body rates ω_b and holds them constant
//! over the step (zero-order hold, the assumption of the plant's own discretisation). Over a
//! step of length h both equations are then integrated exactly:
//!
//! * attitude: q(t+h) = q(t) ⊗ exp(ω_b h / 2), the exact exponential of the constant-rate
//!   rotation (rotation by the angle |ω_b| h about ω_b), then renormalised;
//! * position: ṗ = R(t) v_b with R(t) = R_k exp(K τ), K = (ω_b×) the cross-product matrix, so
//!
//! ```text
//! p(t+h) = p(t) + R_k Φ(h) v_b,   Φ(h) = ∫₀ʰ exp(K τ) dτ
//!        = h I + (1 − cos θ)/|ω|² K + (h − sin θ/|ω|)/|ω|² K²,   θ = |ω| h
//! ```
//!
//!   (a series for θ < 10⁻⁴).
//!
//! The only error for held inputs is round-off (a few ε per step). For inputs that vary within
//! the step, the scheme is that of the zero-order hold: first order in h, with a local error of
//! h²/2 times the input's rate of change.
//!
//! # Geodetic position
//!
//! [`Home::geodetic`] maps a NED offset to latitude, longitude and altitude on the WGS-84
//! ellipsoid (a = 6378137 m, f = 1/298.257223563) as a curvilinear flat-earth map: north is
//! distance along the meridian, east distance along the parallel of the point's latitude,
//! both at the home's altitude, and altitude = alt0 − down:
//!
//! * φ = φ0 + n / (M(φm) + h0), with M the meridian radius of curvature at the mid latitude
//!   φm (one predictor step from φ0): the midpoint rule for the meridian arc ∫ M dφ;
//! * λ = λ0 + e / ((N(φ) + h0) cos φ), with N the prime-vertical radius of curvature;
//!
//! M = a(1 − e²)/(1 − e² sin²φ)^{3/2}, N = a/(1 − e² sin²φ)^{1/2}. The midpoint rule's error on
//! the meridian arc is |M''| Δφ³/24 ≈ 3e²M Δφ³/24: below 3 mm for 50 km north at any
//! latitude (the test compares with the closed-form meridian arc of Helmert's series); the east
//! map is exact along the parallel by construction. What the map neglects is the flat earth's
//! own approximation: a straight NED line of 50 km is not a geodesic (at 45° latitude an
//! eastward straight line and the parallel part by d² tan φ / (2R) ≈ 200 m), which is the
//! flat-earth model's, not this map's. Valid away from the poles (|φ| < 89°).
//!
//! Note: PX4 turns the HIL_GPS fix back into its local frame with an azimuthal-equidistant
//! projection on a sphere of radius 6371 km, so its local position differs from ours by the
//! ratio of the radii (up to 0.5 %, 250 m at 50 km); ArduPilot's JSON backend takes `position`
//! itself and needs no geodetic conversion.

use nalgebra::Matrix3;

/// WGS-84 semi-major axis, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared, e² = f (2 − f).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// Meridian radius of curvature M(φ), m.
pub fn meridian_radius_m(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s * s).powf(1.5)
}

/// Prime-vertical radius of curvature N(φ), m.
pub fn prime_vertical_radius_m(lat_rad: f64) -> f64 {
    let s = lat_rad.sin();
    WGS84_A_M / (1.0 - WGS84_E2 * s * s).sqrt()
}

/// The home point: origin of the NED frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Longitude, deg.
    pub lon_deg: f64,
    /// Altitude, m (the reference of the altitudes returned; MSL for the autopilots).
    pub alt_m: f64,
}

/// A geodetic position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Longitude, deg, in (−180, 180].
    pub lon_deg: f64,
    /// Altitude, m, positive up.
    pub alt_m: f64,
}

impl Home {
    /// PX4's default SITL home (PX4_HOME_LAT/LON/ALT): Zürich, 47.397742 N, 8.545594 E, 488 m.
    pub const PX4_DEFAULT: Home = Home { lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0 };

    /// Latitude, longitude and altitude of the NED offset `pos_ned_m` (see the module doc).
    pub fn geodetic(&self, pos_ned_m: [f64; 3]) -> Geodetic {
        let phi0 = self.lat_deg.to_radians();
        let h0 = self.alt_m;
        let [n, e, d] = pos_ned_m;
        let phi1 = phi0 + n / (meridian_radius_m(phi0) + h0);
        let phi = phi0 + n / (meridian_radius_m(0.5 * (phi0 + phi1)) + h0);
        let lam = self.lon_deg.to_radians() + e / ((prime_vertical_radius_m(phi) + h0) * phi.cos());
        let mut lon_deg = lam.to_degrees();
        if lon_deg > 180.0 {
            lon_deg -= 360.0;
        } else if lon_deg <= -180.0 {
            lon_deg += 360.0;
        }
        Geodetic { lat_deg: phi.to_degrees(), lon_deg, alt_m: h0 - d }
    }
}

/// 3-2-1 Euler angles, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Euler {
    /// Roll φ.
    pub roll_rad: f64,
    /// Pitch θ.
    pub pitch_rad: f64,
    /// Yaw ψ.
    pub yaw_rad: f64,
}

/// Quaternion [w, x, y, z] of 3-2-1 Euler angles (body → NED).
pub fn quat_from_euler(e: Euler) -> [f64; 4] {
    let (sr, cr) = (0.5 * e.roll_rad).sin_cos();
    let (sp, cp) = (0.5 * e.pitch_rad).sin_cos();
    let (sy, cy) = (0.5 * e.yaw_rad).sin_cos();
    [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
}

/// 3-2-1 Euler angles of a unit quaternion [w, x, y, z] (body → NED); pitch in [−π/2, π/2],
/// roll and yaw in (−π, π]. At pitch ±π/2 (gimbal lock) roll absorbs the whole rotation about
/// down and yaw is returned as 0.
pub fn euler_from_quat(q: [f64; 4]) -> Euler {
    let [w, x, y, z] = q;
    let sp = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0);
    let pitch_rad = sp.asin();
    if sp.abs() > 1.0 - 1e-12 {
        // Gimbal lock: R = Rz(ψ) Ry(±π/2) Rx(φ) depends on φ ∓ ψ only, and then
        // q = cos(π/4) [cos((φ ∓ ψ)/2), sin((φ ∓ ψ)/2), …], so the equivalent roll is 2 atan2(x, w).
        let roll_rad = 2.0 * x.atan2(w);
        let roll_rad = (roll_rad + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        return Euler { roll_rad, pitch_rad, yaw_rad: 0.0 };
    }
    Euler {
        roll_rad: (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y)),
        pitch_rad,
        yaw_rad: (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)),
    }
}

/// Rotation matrix R(q) (body → NED) of a quaternion [w, x, y, z] (normalised first).
pub fn rotation_ned_from_frd(q: [f64; 4]) -> Matrix3<f64> {
    let r = rot(q);
    Matrix3::new(r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2])
}

/// R(q) as rows, q normalised first.
fn rot(q: [f64; 4]) -> [[f64; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

fn mul(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The kinematic state: attitude and position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Attitude [w, x, y, z], body (FRD) → NED, unit.
    pub quat_ned_frd: [f64; 4],
    /// Position from home, NED, m.
    pub pos_ned_m: [f64; 3],
}

/// What one step returns besides the new state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicsOutput {
    /// Velocity over ground at the end of the step, NED, m/s (R(q_{k+1}) v_b).
    pub vel_ned_m_s: [f64; 3],
    /// Euler angles at the end of the step.
    pub euler: Euler,
    /// Attitude at the end of the step.
    pub quat_ned_frd: [f64; 4],
    /// Position at the end of the step, NED, m.
    pub pos_ned_m: [f64; 3],
}

impl Kinematics {
    /// A state at `pos_ned_m` with the attitude of `euler`.
    pub fn new(euler: Euler, pos_ned_m: [f64; 3]) -> Self {
        Self { quat_ned_frd: quat_from_euler(euler), pos_ned_m }
    }

    /// Euler angles of the current attitude.
    pub fn euler(&self) -> Euler {
        euler_from_quat(self.quat_ned_frd)
    }

    /// Velocity over ground, NED, for the body velocity `vel_frd_m_s`.
    pub fn vel_ned_m_s(&self, vel_frd_m_s: [f64; 3]) -> [f64; 3] {
        mul(&rot(self.quat_ned_frd), vel_frd_m_s)
    }

    /// Advances by `dt_s` with the body velocity `vel_frd_m_s` and body rates `rates_frd_rad_s`
    /// held over the step (see the module documentation for the scheme). Plain arithmetic on
    /// arrays: no allocation.
    pub fn step(&mut self, vel_frd_m_s: [f64; 3], rates_frd_rad_s: [f64; 3], dt_s: f64) -> KinematicsOutput {
        let w = rates_frd_rad_s;
        let v = vel_frd_m_s;
        let wn = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let theta = wn * dt_s;
        // Φ(h) v = h v + c1 ω × v + c2 ω × (ω × v),
        // c1 = (1 − cos θ)/|ω|², c2 = (h − sin θ/|ω|)/|ω|².
        let (c1, c2) = if theta < 1e-4 {
            // Series: c1 = h²/2 − θ² h²/24, c2 = h³/6 − θ² h³/120 (relative error O(θ⁴)).
            let h2 = dt_s * dt_s;
            let t2 = theta * theta;
            (h2 * (0.5 - t2 / 24.0), h2 * dt_s * (1.0 / 6.0 - t2 / 120.0))
        } else {
            // 1 − cos θ = 2 sin²(θ/2) without the cancellation.
            let sh = (0.5 * theta).sin();
            (2.0 * sh * sh / (wn * wn), (dt_s - theta.sin() / wn) / (wn * wn))
        };
        let wv = cross(w, v);
        let wwv = cross(w, wv);
        let phi_v = [0, 1, 2].map(|i| dt_s * v[i] + c1 * wv[i] + c2 * wwv[i]);
        let dp = mul(&rot(self.quat_ned_frd), phi_v);
        for (p, d) in self.pos_ned_m.iter_mut().zip(dp) {
            *p += d;
        }
        // q ⊗ exp(ω h / 2): rotation by θ about ω/|ω|.
        let [a0, a1, a2, a3] = self.quat_ned_frd;
        let (b0, b1, b2, b3) = if theta > 0.0 {
            let (s, c) = (0.5 * theta).sin_cos();
            let k = s / wn;
            (c, w[0] * k, w[1] * k, w[2] * k)
        } else {
            (1.0, 0.0, 0.0, 0.0)
        };
        let q = [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ];
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        self.quat_ned_frd = q.map(|c| c / n);
        KinematicsOutput {
            vel_ned_m_s: self.vel_ned_m_s(vel_frd_m_s),
            euler: self.euler(),
            quat_ned_frd: self.quat_ned_frd,
            pos_ned_m: self.pos_ned_m,
        }
    }
}
