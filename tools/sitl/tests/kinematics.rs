//! Rigid-body kinematics and the geodetic map.

use aeroplant_sitl::kinematics::*;
use std::f64::consts::PI;

const EPS: f64 = f64::EPSILON;

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// A coordinated level turn: bank φ, body velocity (V, 0, 0), body rates Rᵀ(0, 0, ψ̇) =
/// ψ̇ (0, sin φ, cos φ), for exactly one period. The scheme is exact for held inputs, so the
/// circle closes to round-off: a bound of 8 ε R per step (R = V/ψ̇ the radius) is far below the
/// O(V dt) = 0.25 m a first-order position update would leave after one lap.
#[test]
fn coordinated_turn_closes_its_circle() {
    let v = 25.0;
    let bank: f64 = 30f64.to_radians();
    let g = 9.80665;
    let psi_dot = g * bank.tan() / v;
    let radius = v / psi_dot;
    let n = 20_000usize;
    let period = 2.0 * PI / psi_dot;
    let dt = period / n as f64;
    let mut k = Kinematics::new(Euler { roll_rad: bank, pitch_rad: 0.0, yaw_rad: 0.0 }, [0.0; 3]);
    let rates = [0.0, psi_dot * bank.sin(), psi_dot * bank.cos()];
    let centre = [0.0, radius, 0.0]; // right turn from heading north
    let tol = 8.0 * EPS * radius * n as f64;
    let mut worst_r: f64 = 0.0;
    let mut out = None;
    for step in 1..=n {
        let o = k.step([v, 0.0, 0.0], rates, dt);
        worst_r = worst_r.max((dist(o.pos_ned_m, centre) - radius).abs());
        if step == n / 4 {
            // a quarter turn: heading east, at (R, R, 0)
            assert!(dist(o.pos_ned_m, [radius, radius, 0.0]) < tol, "{:?}", o.pos_ned_m);
            assert!((o.euler.yaw_rad - PI / 2.0).abs() < 1e-9);
            assert!((o.vel_ned_m_s[1] - v).abs() < 1e-9);
        }
        out = Some(o);
    }
    let o = out.unwrap();
    assert!(dist(o.pos_ned_m, [0.0; 3]) < tol, "lap closes to {} m (tolerance {tol} m)", dist(o.pos_ned_m, [0.0; 3]));
    assert!(worst_r < tol, "radius deviates by {worst_r} m (tolerance {tol})");
    assert!((o.euler.roll_rad - bank).abs() < 1e-9 && o.euler.pitch_rad.abs() < 1e-9);
    assert!(o.euler.yaw_rad.abs() < 1e-9, "yaw after a full lap {}", o.euler.yaw_rad);
    assert!(o.pos_ned_m[2].abs() < tol, "a level turn stays level");
}

/// Steady climb: pitch θ = γ + α, body velocity V (cos α, 0, sin α): flight path γ.
#[test]
fn steady_climb() {
    let (v, alpha, gamma): (f64, f64, f64) = (30.0, 0.06, 0.1);
    let mut k = Kinematics::new(Euler { roll_rad: 0.0, pitch_rad: gamma + alpha, yaw_rad: 0.7 }, [5.0, -3.0, -100.0]);
    let dt = 0.004;
    let n = 2500;
    let mut o = None;
    for _ in 0..n {
        o = Some(k.step([v * alpha.cos(), 0.0, v * alpha.sin()], [0.0; 3], dt));
    }
    let o = o.unwrap();
    let t = dt * n as f64;
    let horiz = v * gamma.cos() * t;
    let expect = [5.0 + horiz * 0.7f64.cos(), -3.0 + horiz * 0.7f64.sin(), -100.0 - v * gamma.sin() * t];
    let tol = 8.0 * EPS * v * t * n as f64;
    assert!(dist(o.pos_ned_m, expect) < tol, "{:?} vs {expect:?}", o.pos_ned_m);
    assert!((o.vel_ned_m_s[2] + v * gamma.sin()).abs() < 1e-12, "climb rate {}", -o.vel_ned_m_s[2]);
    assert!((o.euler.pitch_rad - gamma - alpha).abs() < 1e-12);
}

/// Tumbling about a fixed axis for 10⁶ steps: the quaternion stays unit to a few ε
/// (renormalised each step) and the attitude equals the closed-form rotation by the total
/// angle, to a round-off bound growing as the step count.
#[test]
fn quaternion_stays_unit_over_a_million_steps() {
    let n = 1_000_000usize;
    let axis = [0.48, -0.6, 0.64]; // unit
    let rate = 2.3; // rad/s
    let dt = 1e-3;
    let w = axis.map(|a| a * rate);
    let mut k = Kinematics::new(Euler { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: 0.0 }, [0.0; 3]);
    let mut worst: f64 = 0.0;
    for _ in 0..n {
        k.step([0.0; 3], w, dt);
        let q = k.quat_ned_frd;
        worst = worst.max(((q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt() - 1.0).abs());
    }
    assert!(worst <= 4.0 * EPS, "|q| − 1 reached {worst}");
    let angle = rate * dt * n as f64;
    let (s, c) = (0.5 * angle).sin_cos();
    let exact = [c, s * axis[0], s * axis[1], s * axis[2]];
    let q = k.quat_ned_frd;
    let dot = (q[0] * exact[0] + q[1] * exact[1] + q[2] * exact[2] + q[3] * exact[3]).abs().min(1.0);
    let err = 2.0 * dot.acos();
    // each step: a rounding of the angle (ε·θ_step) and of the product (a few ε); plus the
    // rounding of the reference angle itself (ε·angle).
    let tol = n as f64 * 8.0 * EPS + EPS * angle * 4.0;
    assert!(err < tol.max(1e-7), "attitude error {err} rad after {n} steps (tolerance {tol})");
}

#[test]
fn euler_quaternion_round_trip() {
    let mut worst: f64 = 0.0;
    for i in 0..25 {
        for j in 0..17 {
            for l in 0..25 {
                let e = Euler {
                    roll_rad: -PI + 0.001 + i as f64 * (2.0 * PI - 0.002) / 24.0,
                    pitch_rad: -PI / 2.0 + 0.01 + j as f64 * (PI - 0.02) / 16.0,
                    yaw_rad: -PI + 0.001 + l as f64 * (2.0 * PI - 0.002) / 24.0,
                };
                let q = quat_from_euler(e);
                let b = euler_from_quat(q);
                worst = worst.max((b.roll_rad - e.roll_rad).abs());
                worst = worst.max((b.pitch_rad - e.pitch_rad).abs());
                worst = worst.max((b.yaw_rad - e.yaw_rad).abs());
            }
        }
    }
    // pitch within 0.01 rad of ±π/2: the conditioning of roll/yaw is 1/cos θ ≈ 100.
    assert!(worst < 100.0 * 16.0 * EPS, "round trip error {worst}");
}

#[test]
fn gimbal_lock_gives_the_same_rotation() {
    for pitch in [PI / 2.0, -PI / 2.0] {
        let e = Euler { roll_rad: 0.4, pitch_rad: pitch, yaw_rad: -1.1 };
        let b = euler_from_quat(quat_from_euler(e));
        let r1 = rotation_ned_from_frd(quat_from_euler(e));
        let r2 = rotation_ned_from_frd(quat_from_euler(b));
        assert!((r1 - r2).abs().max() < 1e-7, "pitch {pitch}: {b:?}");
        assert_eq!(b.yaw_rad, 0.0);
    }
}

#[test]
fn rotation_convention_is_body_to_ned() {
    // yaw 90°: body x (nose) points east
    let r = rotation_ned_from_frd(quat_from_euler(Euler { roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: PI / 2.0 }));
    let nose = r * nalgebra::Vector3::new(1.0, 0.0, 0.0);
    assert!((nose - nalgebra::Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
    // pitch up 10°: the nose has a negative down component
    let r = rotation_ned_from_frd(quat_from_euler(Euler { roll_rad: 0.0, pitch_rad: 0.1745, yaw_rad: 0.0 }));
    assert!((r * nalgebra::Vector3::new(1.0, 0.0, 0.0)).z < -0.17);
    // roll right 90°: body y (right wing) points down
    let r = rotation_ned_from_frd(quat_from_euler(Euler { roll_rad: PI / 2.0, pitch_rad: 0.0, yaw_rad: 0.0 }));
    assert!((r * nalgebra::Vector3::new(0.0, 1.0, 0.0) - nalgebra::Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
}

/// Meridian arc from the equator, m: Helmert's series in n = f/(2 − f), truncated after n⁴
/// (the next term is of order a n⁵ ≈ 1e-7 m).
fn meridian_arc_m(phi: f64) -> f64 {
    let n = WGS84_F / (2.0 - WGS84_F);
    let (n2, n3, n4) = (n * n, n * n * n, n * n * n * n);
    WGS84_A_M / (1.0 + n)
        * ((1.0 + n2 / 4.0 + n4 / 64.0) * phi - 1.5 * (n - n3 / 8.0) * (2.0 * phi).sin()
            + 15.0 / 16.0 * (n2 - n4 / 4.0) * (4.0 * phi).sin()
            - 35.0 / 48.0 * n3 * (6.0 * phi).sin()
            + 315.0 / 512.0 * n4 * (8.0 * phi).sin())
}

#[test]
fn geodetic_north_matches_the_closed_form_meridian_arc() {
    // The midpoint rule's bound 3 e² M Δφ³ / 24 at 50 km is 2.6 mm; allow 3 mm. A constant
    // radius (M at the home latitude) would be wrong by (3/2) e² sin φ cos φ d²/M ≈ 2 m at 45°,
    // so the test tells the two apart.
    let d = 50_000.0;
    for lat in [0.0, 30.0, 45.0, 60.0, -70.0, 85.0] {
        let home = Home { lat_deg: lat, lon_deg: 10.0, alt_m: 0.0 };
        for sign in [1.0, -1.0] {
            let g = home.geodetic([sign * d, 0.0, 0.0]);
            let arc = meridian_arc_m(g.lat_deg.to_radians()) - meridian_arc_m(lat.to_radians());
            assert!((arc - sign * d).abs() < 3e-3, "lat {lat}, {sign}·50 km: arc {arc} m");
            assert!((g.lon_deg - 10.0).abs() < 1e-12);
        }
    }
    // The constant-radius map is ~2 m off at 45°: the tolerance is meaningful.
    let phi0 = 45f64.to_radians();
    let naive = phi0 + d / meridian_radius_m(phi0);
    let err = (meridian_arc_m(naive) - meridian_arc_m(phi0) - d).abs();
    assert!(err > 1.0, "constant-radius error {err}");
}

#[test]
fn geodetic_east_is_arc_along_the_parallel_and_altitude_is_minus_down() {
    // WGS-84 geodetic → ECEF (closed form): the parallel's radius is √(X² + Y²).
    let ecef = |lat: f64, lon: f64, h: f64| {
        let (p, l) = (lat.to_radians(), lon.to_radians());
        let n = WGS84_A_M / (1.0 - WGS84_E2 * p.sin().powi(2)).sqrt();
        [(n + h) * p.cos() * l.cos(), (n + h) * p.cos() * l.sin(), (n * (1.0 - WGS84_E2) + h) * p.sin()]
    };
    let home = Home { lat_deg: 60.0, lon_deg: 179.9, alt_m: 1200.0 };
    let e = 30_000.0;
    let g = home.geodetic([0.0, e, -250.0]);
    assert!(g.lon_deg < -179.0, "longitude wraps across 180°: {}", g.lon_deg);
    let x = ecef(g.lat_deg, g.lon_deg, home.alt_m);
    let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
    let dlon = (g.lon_deg - home.lon_deg).rem_euclid(360.0).to_radians();
    assert!((r * dlon - e).abs() < 1e-6, "arc along the parallel {} m", r * dlon);
    assert!((g.alt_m - 1450.0).abs() < 1e-12);
    assert!((g.lat_deg - 60.0).abs() < 1e-12);
    // home maps to itself
    let h = Home::PX4_DEFAULT.geodetic([0.0; 3]);
    assert!((h.lat_deg - 47.397742).abs() < 1e-12 && (h.lon_deg - 8.545594).abs() < 1e-12 && h.alt_m == 488.0);
}
