//! Rigid-body partitions of A0, A1, A2 from stability derivatives (paper Sec. IV, Eqs. 16–24),
//! including the gravity terms (−mg/q in A0) and the control columns (Eqs. 22–23).
//!
//! The derivative model is the standard stability-axis linearisation (male-uav README):
//!
//! ```text
//! X = qS[ −(CD_u + 2CD0) û + (CL0 − CD_α) α − CD_q q̂                 − CD_δ δ − CD_δ̇ δ̇̂_c ]
//! Z = qS[ −(CL_u + 2CL0) û − (CL_α + CD0) α − CL_q q̂ − CL_α̇ α̇̂       − CL_δ δ − CL_δ̇ δ̇̂_c ]
//! M = qSc[ (Cm_u + 2Cm0) û + Cm_α α + Cm_q q̂ + Cm_α̇ α̇̂               + Cm_δ δ + Cm_δ̇ δ̇̂_c ]
//! Y = qS[ CY_β β + CY_β̇ β̇̂ + CY_p p̂ + CY_r r̂                         + CY_δ δ + CY_δ̇ δ̇̂_b ]
//! L, N likewise with b_span.
//! ```
//!
//! with û = u/V, α = w/V, β = v/V, q̂ = qc/2V, α̇̂ = α̇c/2V, p̂ = p b/2V, r̂ = r b/2V,
//! β̇̂ = β̇ b/2V, δ̇̂_c = δ̇ c/2V, δ̇̂_b = δ̇ b/2V. Each nondimensional variable is written as a
//! linear function of ξ_R, ξ̇_R, ξ̈_R through the kinematics of [`crate::axes`]; the stability-axis
//! forces are rotated to body axes; the trim forces, which rotate with the body, add the gravity
//! stiffness −[F0]× on the rotation columns (F0 = −m g0 is the body-fixed trim force). Dividing
//! by q and scaling the ξ̇ and ξ̈ columns by V/b and (V/b)² puts the result in RFA form
//! q [A0 ξ + A1 (b/V) ξ̇ + A2 (b/V)² ξ̈], b the RFA semi-chord.

use nalgebra::{DMatrix, Matrix3, SMatrix};

use crate::axes::stability_from_body;
use crate::model::{Derivatives, FlightCondition, GustAxis, MassProps, Reference};

/// Rigid-row partitions (6 rows: Tx, Ty, Tz, Rx, Ry, Rz) in RFA form.
#[derive(Debug, Clone)]
pub struct RigidAero {
    /// 6×6 columns on ξ_R (includes gravity / trim-force rotation).
    pub a0: DMatrix<f64>,
    pub a1: DMatrix<f64>,
    pub a2: DMatrix<f64>,
    /// 6×n_c control columns.
    pub a0c: DMatrix<f64>,
    pub a1c: DMatrix<f64>,
    pub a2c: DMatrix<f64>,
}

type M8x6 = SMatrix<f64, 8, 6>;
type M6x8 = SMatrix<f64, 6, 8>;

// Rows of the nondimensional variable vector n.
const N_U: usize = 0;
const N_ALPHA: usize = 1;
const N_Q: usize = 2;
const N_ALPHADOT: usize = 3;
const N_BETA: usize = 4;
const N_P: usize = 5;
const N_R: usize = 6;
const N_BETADOT: usize = 7;

/// Body-axis air-relative velocity perturbation (u_b, v_b, w_b) = P0 ξ_R + P1 ξ̇_R.
fn velocity_maps(fc: &FlightCondition) -> (SMatrix<f64, 3, 6>, SMatrix<f64, 3, 6>) {
    let u0 = fc.v * fc.alpha0_rad.cos();
    let w0 = fc.v * fc.alpha0_rad.sin();
    let mut p0 = SMatrix::<f64, 3, 6>::zeros();
    let mut p1 = SMatrix::<f64, 3, 6>::zeros();
    p1[(0, 0)] = 1.0;
    p0[(0, 4)] = -w0;
    p1[(1, 1)] = 1.0;
    p0[(1, 3)] = w0;
    p0[(1, 5)] = -u0;
    p1[(2, 2)] = 1.0;
    p0[(2, 4)] = u0;
    (p0, p1)
}

/// Build the rigid partitions from derivatives. `b` is the RFA semi-chord.
pub fn rigid_aero(d: &Derivatives, fc: &FlightCondition, r: &Reference, m: &MassProps) -> RigidAero {
    let v = fc.v;
    let b = r.b_semichord;
    let c = r.c_ref;
    let span = r.b_span.expect("validated: derivatives imply b_span");
    let s_ref = r.s.expect("validated: derivatives imply S");
    let sb: Matrix3<f64> = stability_from_body(fc.alpha0_rad);
    let (p0, p1) = velocity_maps(fc);
    let (sp0, sp1) = (sb * p0, sb * p1);
    let mut omega = SMatrix::<f64, 3, 6>::zeros();
    for i in 0..3 {
        omega[(i, 3 + i)] = 1.0;
    }
    let somega = sb * omega;

    // n = N0 ξ + N1 ξ̇ + N2 ξ̈
    let mut n0 = M8x6::zeros();
    let mut n1 = M8x6::zeros();
    let mut n2 = M8x6::zeros();
    let kc = c / (2.0 * v);
    let kb = span / (2.0 * v);
    for j in 0..6 {
        n0[(N_U, j)] = sp0[(0, j)] / v;
        n0[(N_ALPHA, j)] = sp0[(2, j)] / v;
        n0[(N_BETA, j)] = sp0[(1, j)] / v;
        n1[(N_U, j)] = sp1[(0, j)] / v;
        n1[(N_ALPHA, j)] = sp1[(2, j)] / v;
        n1[(N_BETA, j)] = sp1[(1, j)] / v;
        n1[(N_P, j)] = somega[(0, j)] * kb;
        n1[(N_Q, j)] = somega[(1, j)] * kc;
        n1[(N_R, j)] = somega[(2, j)] * kb;
        // α̇ = ẇ_s / V and β̇ = v̇_s / V, with (ẇ_s, v̇_s) = S (P0 ξ̇ + P1 ξ̈)
        n1[(N_ALPHADOT, j)] = sp0[(2, j)] / v * kc;
        n1[(N_BETADOT, j)] = sp0[(1, j)] / v * kb;
        n2[(N_ALPHADOT, j)] = sp1[(2, j)] / v * kc;
        n2[(N_BETADOT, j)] = sp1[(1, j)] / v * kb;
    }

    // Stability-axis coefficients (rows X, Y, Z, L, M, N) per n.
    let mut coef = M6x8::zeros();
    coef[(0, N_U)] = -(d.cd_u + 2.0 * d.cd0);
    coef[(0, N_ALPHA)] = d.cl0 - d.cd_alpha;
    coef[(0, N_Q)] = -d.cd_q;
    coef[(1, N_BETA)] = d.cy_beta;
    coef[(1, N_P)] = d.cy_p;
    coef[(1, N_R)] = d.cy_r;
    coef[(1, N_BETADOT)] = d.cy_betadot;
    coef[(2, N_U)] = -(d.cl_u + 2.0 * d.cl0);
    coef[(2, N_ALPHA)] = -(d.cl_alpha + d.cd0);
    coef[(2, N_Q)] = -d.cl_q;
    coef[(2, N_ALPHADOT)] = -d.cl_alphadot;
    coef[(3, N_BETA)] = d.cl_beta;
    coef[(3, N_P)] = d.cl_p;
    coef[(3, N_R)] = d.cl_r;
    coef[(3, N_BETADOT)] = d.cl_betadot;
    coef[(4, N_U)] = d.cm_u + 2.0 * d.cm0;
    coef[(4, N_ALPHA)] = d.cm_alpha;
    coef[(4, N_Q)] = d.cm_q;
    coef[(4, N_ALPHADOT)] = d.cm_alphadot;
    coef[(5, N_BETA)] = d.cn_beta;
    coef[(5, N_P)] = d.cn_p;
    coef[(5, N_R)] = d.cn_r;
    coef[(5, N_BETADOT)] = d.cn_betadot;

    // Dimensional factor (per q) and rotation of forces and moments to body axes.
    let dim = [s_ref, s_ref, s_ref, s_ref * span, s_ref * c, s_ref * span];
    let bs = sb.transpose();
    let mut rot_dim = SMatrix::<f64, 6, 6>::zeros();
    for blk in 0..2 {
        for i in 0..3 {
            for j in 0..3 {
                rot_dim[(3 * blk + i, 3 * blk + j)] = bs[(i, j)] * dim[3 * blk + j];
            }
        }
    }
    let f = rot_dim * coef;

    // Gravity / trim-force rotation: Φ × F0 = −[F0]× Φ on the force rows, rotation columns.
    let (st, ct) = fc.theta0_rad.sin_cos();
    let f0 = [m.m * fc.g * st, 0.0, -m.m * fc.g * ct]; // −m g0, g0 = g(−sin θ0, 0, cos θ0)
    let cross = Matrix3::new(0.0, -f0[2], f0[1], f0[2], 0.0, -f0[0], -f0[1], f0[0], 0.0);
    let q = fc.q();
    let mut a0 = DMatrix::from_fn(6, 6, |i, j| (f * n0)[(i, j)]);
    for i in 0..3 {
        for j in 0..3 {
            a0[(i, 3 + j)] -= cross[(i, j)] / q;
        }
    }
    let vb = v / b;
    let f1 = f * n1;
    let f2 = f * n2;
    let a1 = DMatrix::from_fn(6, 6, |i, j| vb * f1[(i, j)]);
    let a2 = DMatrix::from_fn(6, 6, |i, j| vb * vb * f2[(i, j)]);

    // Control columns.
    let nc = d.controls.len();
    let mut a0c = DMatrix::zeros(6, nc);
    let mut a1c = DMatrix::zeros(6, nc);
    for (j, cd) in d.controls.iter().enumerate() {
        let cs = [-cd.cd, cd.cy, -cd.cl, cd.cl_roll, cd.cm, cd.cn];
        let cs_dot =
            [-cd.cd_dot * kc, cd.cy_dot * kb, -cd.cl_dot * kc, cd.cl_roll_dot * kb, cd.cm_dot * kc, cd.cn_dot * kb];
        for i in 0..6 {
            let (mut x0, mut x1) = (0.0, 0.0);
            for k in 0..6 {
                x0 += rot_dim[(i, k)] * cs[k];
                x1 += rot_dim[(i, k)] * cs_dot[k];
            }
            a0c[(i, j)] = x0;
            a1c[(i, j)] = vb * x1;
        }
    }
    RigidAero { a0, a1, a2, a0c, a1c, a2c: DMatrix::zeros(6, nc) }
}

impl RigidAero {
    /// Appends the gust channels (after the controls): a gust of angle g acts on the rigid
    /// body exactly as the measured derivatives say the same change of air-relative flow
    /// angle does, α = g for `w_gust` and β = −g for `v_gust`, with α̇ = ġ (resp. β̇ = −ġ)
    /// for the rate derivatives. A uniform steady gust is then an α (−β) perturbation to
    /// round-off. The penetration of the gust along the aircraft is not in the derivatives; in
    /// the unsteady scenarios the fitted lag terms of the gust columns carry it.
    pub fn with_gusts(mut self, d: &Derivatives, fc: &FlightCondition, r: &Reference, axes: &[GustAxis]) -> Self {
        if axes.is_empty() {
            return self;
        }
        let (v, b, c) = (fc.v, r.b_semichord, r.c_ref);
        let span = r.b_span.expect("validated: derivatives imply b_span");
        let s_ref = r.s.expect("validated: derivatives imply S");
        let (kc, kb, vb) = (c / (2.0 * v), span / (2.0 * v), v / b);
        // Stability-axis coefficients per unit α and α̇̂ (rows X, Y, Z, L, M, N) ...
        let alpha = [d.cl0 - d.cd_alpha, 0.0, -(d.cl_alpha + d.cd0), 0.0, d.cm_alpha, 0.0];
        let alphadot = [0.0, 0.0, -d.cl_alphadot, 0.0, d.cm_alphadot, 0.0];
        // ... and per unit β and β̇̂.
        let beta = [0.0, d.cy_beta, 0.0, d.cl_beta, 0.0, d.cn_beta];
        let betadot = [0.0, d.cy_betadot, 0.0, d.cl_betadot, 0.0, d.cn_betadot];
        let dim = [s_ref, s_ref, s_ref, s_ref * span, s_ref * c, s_ref * span];
        let bs = stability_from_body(fc.alpha0_rad).transpose();
        let to_body = |cs: &[f64; 6]| -> [f64; 6] {
            let mut out = [0.0; 6];
            for blk in 0..2 {
                for i in 0..3 {
                    for j in 0..3 {
                        out[3 * blk + i] += bs[(i, j)] * dim[3 * blk + j] * cs[3 * blk + j];
                    }
                }
            }
            out
        };
        let nc = self.a0c.ncols();
        let ng = axes.len();
        let grow = |m: &DMatrix<f64>| {
            let mut g = DMatrix::zeros(6, nc + ng);
            g.view_mut((0, 0), (6, nc)).copy_from(m);
            g
        };
        let (mut a0c, mut a1c, a2c) = (grow(&self.a0c), grow(&self.a1c), grow(&self.a2c));
        for (k, axis) in axes.iter().enumerate() {
            let (f0, f1, sign, krate) = match axis {
                GustAxis::Vertical => (to_body(&alpha), to_body(&alphadot), 1.0, kc),
                GustAxis::Lateral => (to_body(&beta), to_body(&betadot), -1.0, kb),
            };
            for i in 0..6 {
                a0c[(i, nc + k)] = sign * f0[i];
                a1c[(i, nc + k)] = sign * vb * krate * f1[i];
            }
        }
        self.a0c = a0c;
        self.a1c = a1c;
        self.a2c = a2c;
        self
    }
}
