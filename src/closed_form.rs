//! Classical small-perturbation equations in stability axes, built directly from the
//! nondimensional derivatives in the textbook way (Nelson, *Flight Stability and Automatic
//! Control*, Tables 4.3 and 5.1; Etkin & Reid, *Dynamics of Flight*, §4.9 and §5). This code is
//! deliberately written without the unified assembly's kinematics, so that the identity of the
//! paper's Sec. V (Eqs. 27 and 30) can catch the assembly's mistakes.
//!
//! Longitudinal, x = (u, w, q, θ) (Z_ẇ kept exactly, i.e. divided through by 1 − Z_ẇ):
//!
//! ```text
//! u̇ = X_u u + X_w w + X_q q − g cos Θ θ + X_δ δ + X_δ̇ δ̇
//! (1 − Z_ẇ) ẇ = Z_u u + Z_w w + (V + Z_q) q − g sin Θ θ + Z_δ δ + Z_δ̇ δ̇
//! q̇ = M_u u + M_w w + M_ẇ ẇ + M_q q + M_δ δ + M_δ̇ δ̇
//! θ̇ = q
//! ```
//!
//! Lateral, x = (β, p, r, φ), primed derivatives L′ = (L + (Ixz/Ixx) N)/(1 − Ixz²/(Ixx Izz)):
//!
//! ```text
//! (V − Y_β̇) β̇ = Y_β β + Y_p p + (Y_r − V) r + g cos Θ φ + Y_δ δ + Y_δ̇ δ̇
//! ṗ = L′_β β + L′_β̇ β̇ + L′_p p + L′_r r + L′_δ δ + L′_δ̇ δ̇
//! ṙ = N′_β β + N′_β̇ β̇ + N′_p p + N′_r r + N′_δ δ + N′_δ̇ δ̇
//! φ̇ = p + tan Θ r
//! ```
//!
//! Θ is the trim pitch attitude of the stability axes (γ0 = θ0 − α0); the inertias are
//! rotated from body to stability axes by α0. Inputs are [δ (n_c), δ̇ (n_c), δ̈ (n_c)], the
//! δ̈ columns being zero (no inertial coupling in a derivatives model).
//!
//! An engine ([`with_engine`]) adds the throttle after the surfaces: the body-axis force T d and
//! its moment p × T d about the c.g., resolved on the stability axes x_s = (cos α0, 0, sin α0),
//! z_s = (−sin α0, 0, cos α0), enter as X_δT, Z_δT, M_δT (and Y, L, N when the thrust line
//! leaves the plane of symmetry), per unit throttle.

use nalgebra::DMatrix;

use crate::model::{Derivatives, FlightCondition, MassProps, Reference};

/// A classical 4-state model.
#[derive(Debug, Clone)]
pub struct Classical {
    pub states: [&'static str; 4],
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
}

/// Stability-axis inertias (Ixx_s, Izz_s, Ixz_s) from body-axis ones, rotated by α0.
pub fn stability_inertia(m: &MassProps, alpha0: f64) -> (f64, f64, f64) {
    let (s, c) = alpha0.sin_cos();
    let ixx = m.ixx * c * c + m.izz * s * s - 2.0 * m.ixz * s * c;
    let izz = m.ixx * s * s + m.izz * c * c + 2.0 * m.ixz * s * c;
    let ixz = m.ixz * (c * c - s * s) + (m.ixx - m.izz) * s * c;
    (ixx, izz, ixz)
}

/// Longitudinal (u, w, q, θ).
pub fn longitudinal(d: &Derivatives, fc: &FlightCondition, r: &Reference, m: &MassProps) -> Classical {
    let v = fc.v;
    let q_s = fc.q() * r.s.expect("S");
    let c = r.c_ref;
    let mass = m.m;
    let iyy = m.iyy;
    let theta = fc.theta0_rad - fc.alpha0_rad;
    let g = fc.g;
    let c2v = c / (2.0 * v);

    let xu = -(d.cd_u + 2.0 * d.cd0) * q_s / (mass * v);
    let xw = -(d.cd_alpha - d.cl0) * q_s / (mass * v);
    let xq = -d.cd_q * c2v * q_s / mass;
    let zu = -(d.cl_u + 2.0 * d.cl0) * q_s / (mass * v);
    let zw = -(d.cl_alpha + d.cd0) * q_s / (mass * v);
    let zq = -d.cl_q * c2v * q_s / mass;
    let mu = (d.cm_u + 2.0 * d.cm0) * q_s * c / (v * iyy);
    let mw = d.cm_alpha * q_s * c / (v * iyy);
    let mq = d.cm_q * c2v * q_s * c / iyy;

    // ẇ row before division by (1 − Z_ẇ)
    let rows = LongRows::new(d, fc, r, m);
    let (den, mwd) = (rows.den, rows.mwd);
    let w_row = [zu / den, zw / den, (v + zq) / den, -g * theta.sin() / den];
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            xu,
            xw,
            xq,
            -g * theta.cos(),
            w_row[0],
            w_row[1],
            w_row[2],
            w_row[3],
            mu + mwd * w_row[0],
            mw + mwd * w_row[1],
            mq + mwd * w_row[2],
            mwd * w_row[3],
            0.0,
            0.0,
            1.0,
            0.0,
        ],
    );
    let nc = d.controls.len();
    let mut b = DMatrix::zeros(4, 3 * nc);
    for (j, cd) in d.controls.iter().enumerate() {
        for (col, (cl, cdr, cm, scale)) in
            [(cd.cl, cd.cd, cd.cm, 1.0), (cd.cl_dot, cd.cd_dot, cd.cm_dot, c2v)].into_iter().enumerate()
        {
            let k = col * nc + j;
            let column = rows.input(-cdr * scale * q_s / mass, -cl * scale * q_s / mass, cm * scale * q_s * c / iyy);
            for (i, v) in column.into_iter().enumerate() {
                b[(i, k)] = v;
            }
        }
    }
    Classical { states: ["u", "w", "q", "theta"], a, b }
}

/// `long` and `lat` with the engine's throttle column inserted after the surfaces in each of
/// the δ, δ̇, δ̈ blocks (only δ has terms); see the module doc.
pub fn with_engine(
    long: Classical,
    lat: Classical,
    t: &crate::model::Thrust,
    d: &Derivatives,
    fc: &FlightCondition,
    r: &Reference,
    m: &MassProps,
) -> (Classical, Classical) {
    let nc = d.controls.len();
    let (sa, ca) = fc.alpha0_rad.sin_cos();
    let f = t.direction_body.map(|x| x * t.max_n);
    let p = t.point_body_m;
    let mb = [p[1] * f[2] - p[2] * f[1], p[2] * f[0] - p[0] * f[2], p[0] * f[1] - p[1] * f[0]];
    let (x_s, z_s) = (f[0] * ca + f[2] * sa, -f[0] * sa + f[2] * ca);
    let (l_s, n_s) = (mb[0] * ca + mb[2] * sa, -mb[0] * sa + mb[2] * ca);
    let grow = |c: Classical, col: [f64; 4]| {
        let mut b = DMatrix::zeros(4, 3 * (nc + 1));
        for blk in 0..3 {
            for j in 0..nc {
                b.column_mut(blk * (nc + 1) + j).copy_from(&c.b.column(blk * nc + j));
            }
        }
        for (i, v) in col.iter().enumerate() {
            b[(i, nc)] = *v;
        }
        Classical { b, ..c }
    };
    // The thrust's force and moment per unit mass and inertia, through the same rows as a
    // surface's (the ẇ and β̇ divisions, the primed rolling and yawing moments).
    let long_col = LongRows::new(d, fc, r, m).input(x_s / m.m, z_s / m.m, mb[1] / m.iyy);
    let long = grow(long, [long_col[0], long_col[1], long_col[2], 0.0]);
    let lat_rows = LatRows::new(d, fc, r, m);
    let lat_col = lat_rows.input(f[1] / m.m, l_s / lat_rows.ixx, n_s / lat_rows.izz);
    let lat = grow(lat, [lat_col[0], lat_col[1], lat_col[2], 0.0]);
    (long, lat)
}

/// What the longitudinal rows do to every input column: the ẇ row is divided by 1 − Z_ẇ and
/// q̇ takes M_ẇ ẇ.
struct LongRows {
    /// 1 − Z_ẇ.
    den: f64,
    /// M_ẇ.
    mwd: f64,
}

impl LongRows {
    fn new(d: &Derivatives, fc: &FlightCondition, r: &Reference, m: &MassProps) -> Self {
        let v = fc.v;
        let q_s = fc.q() * r.s.expect("S");
        let c2v = r.c_ref / (2.0 * v);
        let zwd = -d.cl_alphadot * c2v * q_s / (m.m * v);
        let mwd = d.cm_alphadot * c2v * q_s * r.c_ref / (v * m.iyy);
        LongRows { den: 1.0 - zwd, mwd }
    }

    /// The (u̇, ẇ, q̇) column of an input with force X/m, Z/m and moment M/I_yy.
    fn input(&self, x: f64, z: f64, moment: f64) -> [f64; 3] {
        let zd = z / self.den;
        [x, zd, moment + self.mwd * zd]
    }
}

/// What the lateral rows do to every input column: the β̇ row is divided by V − Y_β̇, and the
/// rolling and yawing moments are primed (L′, N′) and take L′_β̇, N′_β̇ on β̇.
struct LatRows {
    q_s: f64,
    span: f64,
    b2v: f64,
    ixx: f64,
    izz: f64,
    i1: f64,
    i2: f64,
    den_i: f64,
    /// V − Y_β̇.
    den: f64,
    lbd: f64,
    nbd: f64,
}

impl LatRows {
    fn new(d: &Derivatives, fc: &FlightCondition, r: &Reference, m: &MassProps) -> Self {
        let v = fc.v;
        let q_s = fc.q() * r.s.expect("S");
        let span = r.b_span.expect("b_span");
        let (ixx, izz, ixz) = stability_inertia(m, fc.alpha0_rad);
        let b2v = span / (2.0 * v);
        let (i1, i2) = (ixz / ixx, ixz / izz);
        let den_i = 1.0 - i1 * i2;
        let ybd = q_s * d.cy_betadot * b2v / m.m;
        let mut rows = LatRows { q_s, span, b2v, ixx, izz, i1, i2, den_i, den: v - ybd, lbd: 0.0, nbd: 0.0 };
        let (lv, nv) = (rows.l(d.cl_betadot * b2v), rows.n(d.cn_betadot * b2v));
        (rows.lbd, rows.nbd) = (rows.lp(lv, nv), rows.np(lv, nv));
        rows
    }

    /// L / I_xx of a rolling-moment coefficient.
    fn l(&self, coef: f64) -> f64 {
        self.q_s * self.span * coef / self.ixx
    }
    /// N / I_zz of a yawing-moment coefficient.
    fn n(&self, coef: f64) -> f64 {
        self.q_s * self.span * coef / self.izz
    }
    /// L′ from L/I_xx and N/I_zz.
    fn lp(&self, lv: f64, nv: f64) -> f64 {
        (lv + self.i1 * nv) / self.den_i
    }
    /// N′ from L/I_xx and N/I_zz.
    fn np(&self, lv: f64, nv: f64) -> f64 {
        (nv + self.i2 * lv) / self.den_i
    }

    /// The (β̇, ṗ, ṙ) column of an input with side force Y/m, L/I_xx and N/I_zz.
    fn input(&self, y: f64, lv: f64, nv: f64) -> [f64; 3] {
        let yd = y / self.den;
        [yd, self.lp(lv, nv) + self.lbd * yd, self.np(lv, nv) + self.nbd * yd]
    }
}

/// Lateral-directional (β, p, r, φ).
pub fn lateral(d: &Derivatives, fc: &FlightCondition, r: &Reference, m: &MassProps) -> Classical {
    let v = fc.v;
    let mass = m.m;
    let theta = fc.theta0_rad - fc.alpha0_rad;
    let g = fc.g;
    let rows = LatRows::new(d, fc, r, m);
    let (q_s, b2v) = (rows.q_s, rows.b2v);

    // Dimensional derivatives per unit mass / inertia.
    let yb = q_s * d.cy_beta / mass;
    let yp = q_s * d.cy_p * b2v / mass;
    let yr = q_s * d.cy_r * b2v / mass;
    let (l, n) = (|coef: f64| rows.l(coef), |coef: f64| rows.n(coef));
    let (lp, np) = (|lv: f64, nv: f64| rows.lp(lv, nv), |lv: f64, nv: f64| rows.np(lv, nv));

    let den = rows.den;
    let beta_row = [yb / den, yp / den, (yr - v) / den, g * theta.cos() / den];
    let lb = lp(l(d.cl_beta), n(d.cn_beta));
    let (lbd, nbd) = (rows.lbd, rows.nbd);
    let lpp = lp(l(d.cl_p * b2v), n(d.cn_p * b2v));
    let lr = lp(l(d.cl_r * b2v), n(d.cn_r * b2v));
    let nb = np(l(d.cl_beta), n(d.cn_beta));
    let npp = np(l(d.cl_p * b2v), n(d.cn_p * b2v));
    let nr = np(l(d.cl_r * b2v), n(d.cn_r * b2v));
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            beta_row[0],
            beta_row[1],
            beta_row[2],
            beta_row[3],
            lb + lbd * beta_row[0],
            lpp + lbd * beta_row[1],
            lr + lbd * beta_row[2],
            lbd * beta_row[3],
            nb + nbd * beta_row[0],
            npp + nbd * beta_row[1],
            nr + nbd * beta_row[2],
            nbd * beta_row[3],
            0.0,
            1.0,
            theta.tan(),
            0.0,
        ],
    );
    let nc = d.controls.len();
    let mut b = DMatrix::zeros(4, 3 * nc);
    for (j, cd) in d.controls.iter().enumerate() {
        for (col, (cy, cl, cn, scale)) in
            [(cd.cy, cd.cl_roll, cd.cn, 1.0), (cd.cy_dot, cd.cl_roll_dot, cd.cn_dot, b2v)].into_iter().enumerate()
        {
            let k = col * nc + j;
            let column = rows.input(q_s * cy * scale / mass, l(cl * scale), n(cn * scale));
            for (i, v) in column.into_iter().enumerate() {
                b[(i, k)] = v;
            }
        }
    }
    Classical { states: ["beta", "p", "r", "phi"], a, b }
}
