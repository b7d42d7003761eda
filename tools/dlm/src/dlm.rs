//! The doublet-lattice AIC: the oscillatory increment over each doublet line, the full
//! influence matrix and `Q_jj(k)`.
//!
//! # Method (Albano & Rodden 1969; Rodden, Taylor & McIntosh 1998)
//!
//! Each panel s carries a line of acceleration-potential doublets on its 1/4-chord line, of
//! constant strength `Δc_p,s` (the panel's lifting pressure), and the normalwash is satisfied at
//! each panel's 3/4-chord mid-span point r:
//!
//! `w_r/V = Σ_s A[r, s](k) Δc_p,s`, `A = A0 + ΔA(k)`,
//! `ΔA[r, s] = (Δx_s / 8π) ∫_{−e}^{e} [P1(η)/r1² + P2(η)/r1⁴] dη`,
//!
//! with `A0` the vortex-lattice steady part ([`crate::vlm`]), `P1`, `P2` the incremental kernel
//! numerators of [`crate::kernel`] evaluated at the point η of the doublet line (local frame of
//! the sending panel: `ȳ`, `z̄` of the receiving point, `x0 = x̄ − η tan Λ`,
//! `r1² = (ȳ − η)² + z̄²`). Then
//!
//! `Q_jj(k) = −A(k)⁻¹`: `Δc_p = Q_jj · (w/V)`, with `w/V` the normalwash of the motion
//! (`W = −(D1 + i k_p D2)`, an angle of attack), panelaero's and NASTRAN's sign.
//!
//! **Quartic approximation** (Rodden, Taylor & McIntosh 1998): `P1` and `P2` are sampled at
//! `η = −e, −e/2, 0, e/2, e` and replaced by the quartic through these five values,
//! `P(η) ≈ Σ_{m=0}^{4} a_m η^m`; the spanwise integrals are then exact:
//! `∫ P/r1² = Σ a_m I_m`, `∫ P/r1⁴ = Σ a_m L_m` with
//! `I_m = ∫_{−e}^{e} η^m/((η−ȳ)²+z̄²) dη`, `L_m = ∫_{−e}^{e} η^m/((η−ȳ)²+z̄²)² dη`.
//! We evaluate these moments in our own way rather than with the 1998 paper's expanded closed
//! forms (which are the same integrals written out, with their own near-planar series):
//!
//! - near the line (`ȳ² + z̄² < (3e)²`) by the recurrences
//!   `I_m = M_{m−2} + 2ȳ I_{m−1} − (ȳ²+z̄²) I_{m−2}`, `L_m = I_{m−2} + 2ȳ L_{m−1} − (ȳ²+z̄²) L_{m−2}`
//!   (`M_j = ∫ η^j dη`) from the closed forms `I_0 = atan2(2e|z̄|, ȳ²+z̄²−e²)/|z̄|`,
//!   `I_1 − ȳ I_0 = ½ ln(((e−ȳ)²+z̄²)/((e+ȳ)²+z̄²))`,
//!   `L_0 = [t/(t²+z̄²)]/(2z̄²) + I_0/(2z̄²)`, `L_1 − ȳ L_0 = [−1/(2(t²+z̄²))]` (t = η − ȳ);
//! - in the coplanar case (`|z̄| ≤ 10⁻³ e`, Rodden's threshold) `z̄ = 0`: `I_0` is Hadamard's
//!   finite part `−2e/(e² − ȳ²)`, the logarithm a principal value, and the nonplanar term
//!   vanishes (`T2* ∝ z̄`);
//! - far from the line by 10-point Gauss–Legendre quadrature of the same moments (the
//!   integrands are smooth there, and the recurrences would cancel digits).
//!
//! The parabolic method (Rodden, Giesing & Kálmán 1971) is the same with three samples; the
//! quartic one keeps its accuracy for panels whose span is a sizeable fraction of the
//! wavelength (`k_p e` up to ~1).
//!
//! # Evaluation
//!
//! The (receiving point × sending panel) kernel is evaluated column by column (one sending
//! panel, all receiving points) on all cores ([`crate::parallel`]); no allocation happens per
//! element (five kernel samples and the moments live on the stack). The AIC is factorised once
//! per k (LU with partial pivoting); `Q_jj` is its negated inverse, and products `Q_jj · W`
//! are solved from the factors without forming the inverse ([`Aic::qjj_times`]).

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use nalgebra::{Complex, DMatrix};

use crate::geometry::{PanelGeom, PanelSet};
use crate::kernel::{self, Fit, IntegralApprox};
use crate::{check_k, check_mach, parallel, vlm, DlmError, C64};

/// The spanwise approximation of the incremental kernel over each doublet line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SpanwiseFit {
    /// Quartic through five samples (Rodden, Taylor & McIntosh 1998): for panels wide against
    /// the wavelength (large k · span of a panel).
    Quartic,
    /// Parabola through three samples (Rodden, Giesing & Kálmán 1971): the default, the method
    /// of NASTRAN's classic DLM and of panelaero's default (see `docs/dlm.md` for the choice).
    #[default]
    Parabolic,
}

/// Options of the AIC computation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AicOptions {
    /// Spanwise approximation of the incremental kernel.
    pub spanwise: SpanwiseFit,
    /// Exponential approximation of the kernel integrals.
    pub approx: IntegralApprox,
    /// Threads (0: all available cores).
    pub threads: usize,
}

/// Time spent per stage (for the benchmark).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    pub kernel: Duration,
    pub solve: Duration,
}

/// The AIC of one panel set at one Mach number; the steady VLM part is computed once.
#[derive(Debug, Clone)]
pub struct Aic<'a> {
    pub set: &'a PanelSet,
    pub mach: f64,
    /// Reference semichord b (m): our k = ω b/V becomes the kernel's k_p = k/b.
    pub b_ref: f64,
    pub options: AicOptions,
    /// The steady VLM influence matrix A0.
    pub steady: DMatrix<f64>,
    pub steady_time: Duration,
}

impl<'a> Aic<'a> {
    /// Check the Mach number and reference semichord and compute the steady part.
    pub fn new(set: &'a PanelSet, mach: f64, b_ref: f64, options: AicOptions) -> Result<Aic<'a>, DlmError> {
        check_mach(mach)?;
        if !(b_ref.is_finite() && b_ref > 0.0) {
            return Err(DlmError::Input { what: "b_ref_semichord".into(), message: format!("{b_ref}: must be > 0") });
        }
        let t = Instant::now();
        let steady = vlm::steady_aic(set, mach, parallel::threads(options.threads));
        Ok(Aic { set, mach, b_ref, options, steady, steady_time: t.elapsed() })
    }

    /// The oscillatory increment ΔA(k) (zero at k = 0).
    pub fn increment(&self, k: f64) -> Result<DMatrix<C64>, DlmError> {
        check_k(&[k])?;
        let o = self.options;
        Ok(increment(self.set, self.mach, k / self.b_ref, Fit::new(o.approx), o.spanwise, o.threads))
    }

    /// The full influence matrix A(k) = A0 + ΔA(k) (w/V at the normalwash points per Δc_p).
    pub fn influence(&self, k: f64) -> Result<DMatrix<C64>, DlmError> {
        let mut a = if k == 0.0 {
            check_k(&[k])?;
            DMatrix::<C64>::zeros(self.set.len(), self.set.len())
        } else {
            self.increment(k)?
        };
        for (x, s) in a.iter_mut().zip(self.steady.iter()) {
            *x += *s;
        }
        Ok(a)
    }

    /// `Q_jj(k) = −A(k)⁻¹` (Δc_p per w/V), with the time spent in the kernel and the inversion.
    pub fn qjj_timed(&self, k: f64) -> Result<(DMatrix<C64>, Timing), DlmError> {
        let t0 = Instant::now();
        let a = self.influence(k)?;
        let t1 = Instant::now();
        let n = a.nrows();
        let eye = DMatrix::<C64>::identity(n, n);
        let mut q = solve_parallel(a, &eye, k, self.options.threads)?;
        q.iter_mut().for_each(|x| *x = -*x);
        Ok((q, Timing { kernel: t1 - t0, solve: t1.elapsed() }))
    }

    /// `Q_jj(k) = −A(k)⁻¹`.
    pub fn qjj(&self, k: f64) -> Result<DMatrix<C64>, DlmError> {
        self.qjj_timed(k).map(|(q, _)| q)
    }

    /// `Q_jj(k) · rhs` from the LU factors, without forming the inverse.
    pub fn qjj_times(&self, k: f64, rhs: &DMatrix<C64>) -> Result<DMatrix<C64>, DlmError> {
        self.qjj_times_timed(k, rhs).map(|(q, _)| q)
    }

    /// As [`Aic::qjj_times`], with the time spent in the kernel and the solve.
    pub fn qjj_times_timed(&self, k: f64, rhs: &DMatrix<C64>) -> Result<(DMatrix<C64>, Timing), DlmError> {
        if rhs.nrows() != self.set.len() {
            return Err(DlmError::Input {
                what: "normalwash matrix".into(),
                message: format!("{} rows for {} panels", rhs.nrows(), self.set.len()),
            });
        }
        let t0 = Instant::now();
        let a = self.influence(k)?;
        let t1 = Instant::now();
        let mut x = solve_parallel(a, rhs, k, self.options.threads)?;
        x.iter_mut().for_each(|v| *v = -*v);
        Ok((x, Timing { kernel: t1 - t0, solve: t1.elapsed() }))
    }
}

/// Solve `A X = B` by LU (partial pivoting; faer's blocked, SIMD factorisation, the solver the
/// main crate already uses), the right-hand sides split over the threads.
fn solve_parallel(a: DMatrix<C64>, b: &DMatrix<C64>, k: f64, threads: usize) -> Result<DMatrix<C64>, DlmError> {
    use faer::linalg::solvers::SolveCore;
    let n = a.nrows();
    let lu = faer::Mat::<C64>::from_fn(n, n, |i, j| a[(i, j)]).partial_piv_lu();
    drop(a);
    let m = b.ncols();
    let threads = parallel::threads(threads).clamp(1, m.max(1));
    let per = m.div_ceil(threads);
    let lu = &lu;
    let blocks: Vec<(usize, faer::Mat<C64>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let c0 = (t * per).min(m);
                let c1 = ((t + 1) * per).min(m);
                s.spawn(move || {
                    let mut x = faer::Mat::<C64>::from_fn(n, c1 - c0, |i, j| b[(i, c0 + j)]);
                    lu.solve_in_place_with_conj(faer::Conj::No, x.as_mut());
                    (c0, x)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("solve thread")).collect()
    });
    let mut x = DMatrix::<C64>::zeros(n, m);
    for (c0, blk) in blocks {
        for j in 0..blk.ncols() {
            for i in 0..n {
                let v = blk[(i, j)];
                // A singular A (a zero pivot) shows as inf/NaN in the solution.
                if !(v.re.is_finite() && v.im.is_finite()) {
                    return Err(DlmError::Singular { k });
                }
                x[(i, c0 + j)] = v;
            }
        }
    }
    Ok(x)
}

/// The oscillatory increment ΔA at the kernel's k_p = ω/V (1/m), on `threads` threads.
pub fn increment(set: &PanelSet, mach: f64, kp: f64, fit: Fit, spanwise: SpanwiseFit, threads: usize) -> DMatrix<C64> {
    let n = set.len();
    let mut a = DMatrix::<C64>::zeros(n, n);
    let geom = &set.geom;
    parallel::fill_columns(a.as_mut_slice(), n, parallel::threads(threads), |s, col| {
        let gs = &geom[s];
        for (r, out) in col.iter_mut().enumerate() {
            *out = element(&geom[r], gs, kp, mach, &fit, spanwise);
        }
    });
    a
}

/// Gauss–Legendre nodes and weights on [−1, 1], 10 points.
const GL_X: [f64; 5] = [
    0.148_874_338_981_631_2,
    0.433_395_394_129_247_2,
    0.679_409_568_299_024_4,
    0.865_063_366_688_984_5,
    0.973_906_528_517_171_7,
];
const GL_W: [f64; 5] = [
    0.295_524_224_714_752_9,
    0.269_266_719_309_996_4,
    0.219_086_362_515_982,
    0.149_451_349_150_580_6,
    0.066_671_344_308_688_1,
];

/// The spanwise moments `I_m`, `L_m` (m = 0..4) over `η ∈ [−e, e]` for the receiving point at
/// `(ȳ, z̄)`; `planar` means `z̄ = 0` (then only `I` is meaningful, as finite part).
#[inline]
pub(crate) fn moments(y: f64, z: f64, e: f64, planar: bool) -> ([f64; 5], [f64; 5]) {
    let mut im = [0.0; 5];
    let mut lm = [0.0; 5];
    let z2 = if planar { 0.0 } else { z * z };
    let rho2 = y * y + z2;
    if rho2 >= 9.0 * e * e {
        for (xg, wg) in GL_X.iter().zip(GL_W.iter()) {
            for sgn in [-1.0, 1.0] {
                let eta = sgn * xg * e;
                let q = (eta - y) * (eta - y) + z2;
                let w1 = wg * e / q;
                let w2 = w1 / q;
                let mut p = 1.0;
                for m in 0..5 {
                    im[m] += w1 * p;
                    lm[m] += w2 * p;
                    p *= eta;
                }
            }
        }
        return (im, lm);
    }
    let (tm, tp) = (-e - y, e - y); // t = η − ȳ at the ends
    let mom = |j: usize| -> f64 {
        if j % 2 == 1 {
            0.0
        } else {
            2.0 * e.powi(j as i32 + 1) / (j as f64 + 1.0)
        }
    };
    let log_term = 0.5 * ((tp * tp + z2) / (tm * tm + z2)).ln();
    if planar {
        im[0] = -2.0 * e / (e * e - y * y);
    } else {
        let az = z.abs();
        im[0] = (2.0 * e * az).atan2(rho2 - e * e) / az;
    }
    im[1] = log_term + y * im[0];
    for m in 2..5 {
        im[m] = mom(m - 2) + 2.0 * y * im[m - 1] - rho2 * im[m - 2];
    }
    if !planar {
        let f = |t: f64| t / (t * t + z2);
        lm[0] = (f(tp) - f(tm) + im[0]) / (2.0 * z2);
        let l1 = -0.5 / (tp * tp + z2) + 0.5 / (tm * tm + z2);
        lm[1] = l1 + y * lm[0];
        for m in 2..5 {
            lm[m] = im[m - 2] + 2.0 * y * lm[m - 1] - rho2 * lm[m - 2];
        }
    }
    (im, lm)
}

/// Quartic through the samples at η = −e, −e/2, 0, e/2, e: coefficients a0..a4.
#[inline]
fn quartic(p: &[C64; 5], e: f64) -> [C64; 5] {
    let h = 0.5 * e;
    let [pm2, pm1, p0, pp1, pp2] = *p;
    [
        p0,
        (pm2 - pm1 * 8.0 + pp1 * 8.0 - pp2) / (12.0 * h),
        (-pm2 + pm1 * 16.0 - p0 * 30.0 + pp1 * 16.0 - pp2) / (24.0 * h * h),
        (-pm2 + pm1 * 2.0 - pp1 * 2.0 + pp2) / (12.0 * h * h * h),
        (pm2 - pm1 * 4.0 + p0 * 6.0 - pp1 * 4.0 + pp2) / (24.0 * h * h * h * h),
    ]
}

/// Parabola through the samples at η = −e, 0, e (entries 0, 2, 4 of `p`): a0, a1, a2, 0, 0.
#[inline]
fn parabola(p: &[C64; 5], e: f64) -> [C64; 5] {
    let zero = Complex::new(0.0, 0.0);
    [p[2], (p[4] - p[0]) / (2.0 * e), (p[0] - p[2] * 2.0 + p[4]) / (2.0 * e * e), zero, zero]
}

/// ΔA[r, s]: the increment of normalwash at receiving panel `gr`'s normalwash point per unit
/// Δc_p on sending panel `gs`.
#[inline]
pub(crate) fn element(gr: &PanelGeom, gs: &PanelGeom, kp: f64, mach: f64, fit: &Fit, spanwise: SpanwiseFit) -> C64 {
    let e = gs.semispan;
    let (cs, ss) = (gs.cos_dihedral, gs.sin_dihedral);
    let d = [gr.control[0] - gs.load[0], gr.control[1] - gs.load[1], gr.control[2] - gs.load[2]];
    let xb = d[0];
    let yb = d[1] * cs + d[2] * ss;
    let zraw = d[2] * cs - d[1] * ss;
    let planar = zraw.abs() <= 1e-3 * e;
    let zb = if planar { 0.0 } else { zraw };
    // cos and sin of γr − γs
    let cd = gr.cos_dihedral * cs + gr.sin_dihedral * ss;
    let sd = gr.sin_dihedral * cs - gr.cos_dihedral * ss;
    let mut p1 = [Complex::new(0.0, 0.0); 5];
    let mut p2 = [Complex::new(0.0, 0.0); 5];
    let quartic_fit = spanwise == SpanwiseFit::Quartic;
    for (j, f) in [-1.0, -0.5, 0.0, 0.5, 1.0].iter().enumerate() {
        if !quartic_fit && (j == 1 || j == 3) {
            continue;
        }
        let eta = f * e;
        let x0 = xb - eta * gs.tan_sweep;
        let dy = yb - eta;
        let r1 = (dy * dy + zb * zb).sqrt();
        let (q1, q2) = kernel::incremental(fit, x0, r1, kp, mach);
        p1[j] = q1 * cd;
        if !planar {
            let t2 = zb * (zb * cd - dy * sd);
            p2[j] = q2 * t2;
        }
    }
    let (im, lm) = moments(yb, zb, e, planar);
    let fit_poly = |p: &[C64; 5]| if quartic_fit { quartic(p, e) } else { parabola(p, e) };
    let a1 = fit_poly(&p1);
    let mut sum = Complex::new(0.0, 0.0);
    for m in 0..5 {
        sum += a1[m] * im[m];
    }
    if !planar {
        let a2 = fit_poly(&p2);
        for m in 0..5 {
            sum += a2[m] * lm[m];
        }
    }
    sum * (gs.chord / (8.0 * PI))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Simpson quadrature of η^m/q and η^m/q² (q = (η−y)²+z²) for z ≠ 0.
    fn moments_quadrature(y: f64, z: f64, e: f64) -> ([f64; 5], [f64; 5]) {
        let n = 200_000;
        let h = 2.0 * e / n as f64;
        let mut im = [0.0; 5];
        let mut lm = [0.0; 5];
        for i in 0..=n {
            let eta = -e + i as f64 * h;
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            } * h
                / 3.0;
            let q = (eta - y) * (eta - y) + z * z;
            for m in 0..5 {
                im[m] += w * eta.powi(m as i32) / q;
                lm[m] += w * eta.powi(m as i32) / (q * q);
            }
        }
        (im, lm)
    }

    #[test]
    fn moments_match_quadrature() {
        let e = 0.5;
        for &(y, z) in &[(0.1, 0.3), (0.9, 0.05), (-0.7, 0.4), (1.2, 0.8), (2.0, 1.5), (0.3, 2.5), (5.0, 0.2)] {
            let (im, lm) = moments(y, z, e, false);
            let (iq, lq) = moments_quadrature(y, z, e);
            for m in 0..5 {
                let si = iq[m].abs().max(1e-3);
                let sl = lq[m].abs().max(1e-3);
                assert!((im[m] - iq[m]).abs() < 1e-8 * si.max(1.0), "I{m}({y},{z}): {} vs {}", im[m], iq[m]);
                assert!((lm[m] - lq[m]).abs() < 1e-7 * sl.max(1.0), "L{m}({y},{z}): {} vs {}", lm[m], lq[m]);
            }
        }
    }

    #[test]
    fn planar_finite_part() {
        // Outside the span the planar moments are ordinary integrals: compare with quadrature at
        // tiny z; inside, I0 is Hadamard's finite part.
        let e = 0.5;
        let (im, _) = moments(1.3, 0.0, e, true);
        let (iq, _) = moments_quadrature(1.3, 1e-9, e);
        for m in 0..5 {
            assert!((im[m] - iq[m]).abs() < 1e-7, "I{m}: {} vs {}", im[m], iq[m]);
        }
        let (im, _) = moments(0.2, 0.0, e, true);
        assert!((im[0] - (-2.0 * e / (e * e - 0.04))).abs() < 1e-14);
    }

    #[test]
    fn quartic_is_exact_on_quartics() {
        let e = 0.8;
        let poly = |x: f64| Complex::new(1.0 - 2.0 * x + 0.5 * x * x + 3.0 * x * x * x - x.powi(4), x);
        let p = [poly(-e), poly(-0.5 * e), poly(0.0), poly(0.5 * e), poly(e)];
        let a = quartic(&p, e);
        let want = [1.0, -2.0, 0.5, 3.0, -1.0];
        for m in 0..5 {
            assert!((a[m].re - want[m]).abs() < 1e-12, "{m}: {}", a[m]);
        }
        assert!((a[1].im - 1.0).abs() < 1e-12);
    }
}
