//! The kernel of the subsonic oscillatory lifting-surface integral equation and its
//! incremental (oscillatory minus steady) part.
//!
//! # Equations
//!
//! Landahl's nonplanar kernel (Landahl 1967, in the form of Rodden, Giesing & Kálmán 1971):
//! for a sending point on a doublet line and a receiving point at streamwise distance `x0`,
//! cross-flow distance `r1` (in the y–z plane),
//!
//! `K = e^{−i k x0} [K1 T1 + K2 T2*/r1²] / r1²`, with
//!
//! - `β² = 1 − M²`, `R = √(x0² + β² r1²)`, `u1 = (M R − x0)/(β² r1)`, `k1 = k r1` (`k = ω/V`, 1/m);
//! - `K1 = −I1 − M r1 e^{−i k1 u1} / (R √(1+u1²))`;
//! - `K2 = 3 I2 + i k1 M² r1² e^{−i k1 u1} / (R² √(1+u1²))
//!        + M r1 [(1+u1²) β² r1²/R² + 2 + M r1 u1/R] e^{−i k1 u1} / (R (1+u1²)^{3/2})`;
//! - `I1 = ∫_{u1}^∞ e^{−i k1 u} (1+u²)^{−3/2} du`, `I2 = ∫_{u1}^∞ e^{−i k1 u} (1+u²)^{−5/2} du`;
//! - the direction factors `T1 = cos(γr − γs) = n_r·n_s`, `T2* = (n_s·ρ)(n_r·ρ)` with ρ the
//!   cross-flow separation (receiving minus sending point);
//! - the steady parts (k = 0, closed form): `K10 = −1 − x0/R`,
//!   `K20 = 2 + x0 (2 + β² r1²/R²)/R`.
//!
//! At `r1 = 0` the limits are taken: `K1 → −2`, `K2 → 4` for `x0 > 0` (behind the sending
//! point), 0 ahead of it.
//!
//! The DLM uses the *incremental* kernel, the VLM supplying the steady part: the functions here
//! return `P1 = −(K1 e^{−i k x0} − K10) T1` and `P2 = −(K2 e^{−i k x0} − K20) T2*`, the
//! numerators of the planar (1/r1²) and nonplanar (1/r1⁴) parts, with the sign that makes them
//! add to the VLM's normalwash convention ([`crate::vlm`]).
//!
//! # The integrals I1, I2 (our choice: Desmarais 1982)
//!
//! Integrating by parts with `g(u) = 1 − u/√(1+u²)` (Rodden, Giesing & Kálmán 1971, App. A):
//!
//! - `I1 = e^{−i k1 u1} [g(u1) − i k1 I0]`,
//! - `3 I2 = e^{−i k1 u1} [(2 + i k1 u1) g(u1) − u1 (1+u1²)^{−3/2} − i k1 I0 + k1² J0]`,
//!
//! `I0 = e^{i k1 u1} ∫_{u1}^∞ g(u) e^{−i k1 u} du`, `J0 = e^{i k1 u1} ∫_{u1}^∞ u g(u) e^{−i k1 u} du`,
//! which are closed form once `g` is approximated by exponentials `g(u) ≈ Σ a_n e^{−b_n u}`
//! (`u ≥ 0`): `I0 = Σ a_n e^{−b_n u1}/(b_n + i k1)`,
//! `J0 = Σ a_n e^{−b_n u1} [u1/(b_n + i k1) + 1/(b_n + i k1)²]`. For `u1 < 0` the symmetry of
//! the integrands gives `I(u1) = 2 Re I(0) − Re I(|u1|) + i Im I(|u1|)`.
//!
//! Two exponential fits are implemented ([`IntegralApprox`]):
//!
//! - **Desmarais (1982)**, 12 terms, `b_n = 2ⁿ b`, `b = 0.009054814793`: the fit of Rodden,
//!   Taylor & McIntosh's 1998 quartic DLM. Its largest error on `g` is 2.5e-5 (at u ≈ 0.58;
//!   the unit test checks it on u ∈ [0, 100]), and its smallest exponent `2b = 0.018` keeps the slow
//!   tail of `g` (`~1/(2u²)`) right out to `u1 ~ 100`, which matters for receiving points far
//!   behind the sending line (the wing-to-tail terms).
//! - **Laschka (1963)**, 11 terms, `b_n = 0.372 n`: the classical fit of the parabolic DLM
//!   (NASTRAN, panelaero). Its error on `g` is 1.3e-3 (at u ≈ 15, where its tail, decaying like
//!   `e^{−0.372 u}`, can no longer follow `g ~ 1/(2u²)`).
//!
//! The default is Laschka with the parabolic spanwise fit: the classic DLM of NASTRAN and
//! panelaero's default, so tables made with them are reproduced to round-off (docs/dlm.md gives
//! the choice). Desmarais is fifty times more accurate on `g` at the same cost, its smallest
//! exponent follows the slow tail of `g` that the far (wing-to-tail) terms reach, and it is the
//! fit the quartic method was published with: `--spanwise quartic --integrals desmarais`.

use nalgebra::Complex;

use crate::C64;

/// Which exponential approximation of `g(u) = 1 − u/√(1+u²)` evaluates I1 and I2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IntegralApprox {
    /// Desmarais (1982), 12 terms (with the quartic spanwise fit it was published with).
    Desmarais,
    /// Laschka (1963), 11 terms: the default, with the parabolic spanwise fit (the classic DLM).
    #[default]
    Laschka,
}

const DESMARAIS_A: [f64; 12] = [
    0.000319759140,
    -0.000055461471,
    0.002726074362,
    0.005749551566,
    0.031455895072,
    0.106031126212,
    0.406838011567,
    0.798112357155,
    -0.417749229098,
    0.077480713894,
    -0.012677284771,
    0.001787032960,
];
const DESMARAIS_B: f64 = 0.009054814793;

const LASCHKA_A: [f64; 11] = [
    0.24186198, -2.7918027, 24.991079, -111.59196, 271.43549, -305.75288, -41.183630, 545.98537, -644.78155, 328.72755,
    -64.279511,
];
const LASCHKA_C: f64 = 0.372;

impl IntegralApprox {
    /// The coefficients `(a_n, b_n)` of the exponential fit (at most 12 terms).
    #[inline]
    fn terms(self) -> ([f64; 12], [f64; 12], usize) {
        let mut a = [0.0; 12];
        let mut b = [0.0; 12];
        match self {
            IntegralApprox::Desmarais => {
                a.copy_from_slice(&DESMARAIS_A);
                let mut p = 1.0;
                for bn in b.iter_mut() {
                    p *= 2.0;
                    *bn = p * DESMARAIS_B;
                }
                (a, b, 12)
            }
            IntegralApprox::Laschka => {
                a[..11].copy_from_slice(&LASCHKA_A);
                for (n, bn) in b.iter_mut().take(11).enumerate() {
                    *bn = (n + 1) as f64 * LASCHKA_C;
                }
                (a, b, 11)
            }
        }
    }

    /// The fit of `g(u)`, for testing its accuracy.
    pub fn g_fit(self, u: f64) -> f64 {
        let (a, b, m) = self.terms();
        (0..m).map(|n| a[n] * (-b[n] * u).exp()).sum()
    }
}

/// Precomputed fit coefficients (avoids rebuilding the tables in the kernel loop).
#[derive(Debug, Clone, Copy)]
pub struct Fit {
    a: [f64; 12],
    b: [f64; 12],
    m: usize,
}

impl Fit {
    pub fn new(approx: IntegralApprox) -> Fit {
        let (a, b, m) = approx.terms();
        Fit { a, b, m }
    }
}

/// `g(u) = 1 − u/√(1+u²)`, without cancellation for large u.
#[inline]
fn g_exact(u: f64) -> f64 {
    let s = (1.0 + u * u).sqrt();
    if u >= 0.0 {
        1.0 / (s * (s + u))
    } else {
        1.0 - u / s
    }
}

/// `(I1, 3 I2)` for `u1 >= 0`.
#[inline]
fn i12_nonneg(fit: &Fit, u1: f64, k1: f64) -> (C64, C64) {
    let mut i0 = Complex::new(0.0, 0.0);
    let mut j0 = Complex::new(0.0, 0.0);
    for n in 0..fit.m {
        let b = fit.b[n];
        let ex = fit.a[n] * (-b * u1).exp();
        // 1/(b + i k1) = (b − i k1)/(b² + k1²)
        let d = b * b + k1 * k1;
        let inv = Complex::new(b / d, -k1 / d);
        i0 += inv * ex;
        j0 += (inv * u1 + inv * inv) * ex;
    }
    let s = (1.0 + u1 * u1).sqrt();
    let g = g_exact(u1);
    let ik1 = Complex::new(0.0, k1);
    let ph = Complex::new((k1 * u1).cos(), -(k1 * u1).sin());
    let i1 = ph * (Complex::new(g, 0.0) - ik1 * i0);
    let i2x3 =
        ph * ((Complex::new(2.0, k1 * u1)) * g - Complex::new(u1 / (s * s * s), 0.0) - ik1 * i0 + j0 * (k1 * k1));
    (i1, i2x3)
}

/// `(I1, 3 I2)` at `u1` (any sign) and `k1 = k r1 >= 0`.
#[inline]
pub fn integrals(fit: &Fit, u1: f64, k1: f64) -> (C64, C64) {
    if u1 >= 0.0 {
        i12_nonneg(fit, u1, k1)
    } else {
        let (a0, b0) = i12_nonneg(fit, 0.0, k1);
        let (a, b) = i12_nonneg(fit, -u1, k1);
        (Complex::new(2.0 * a0.re - a.re, a.im), Complex::new(2.0 * b0.re - b.re, b.im))
    }
}

/// The incremental kernel numerators without the direction factors:
/// `(−(K1 e^{−i k x0} − K10), −(K2 e^{−i k x0} − K20))`, at streamwise distance `x0`,
/// cross-flow distance `r1 >= 0`, `k = ω/V` (1/m), Mach `mach`.
#[inline]
pub fn incremental(fit: &Fit, x0: f64, r1: f64, k: f64, mach: f64) -> (C64, C64) {
    let ph0 = Complex::new((k * x0).cos(), -(k * x0).sin());
    if r1 <= 1e-14 * x0.abs() || r1 == 0.0 {
        return if x0 > 0.0 {
            let one = Complex::new(1.0, 0.0);
            // K1 -> -2, K10 -> -2; K2 -> 4, K20 -> 4
            (-(ph0 * -2.0 + 2.0), -(ph0 * 4.0 - one * 4.0))
        } else {
            (Complex::new(0.0, 0.0), Complex::new(0.0, 0.0))
        };
    }
    let m = mach;
    let beta2 = 1.0 - m * m;
    let r1s = r1 * r1;
    let rr = (x0 * x0 + beta2 * r1s).sqrt();
    let u1 = (m * rr - x0) / (beta2 * r1);
    let k1 = k * r1;
    let (i1, i2x3) = integrals(fit, u1, k1);
    let s2 = 1.0 + u1 * u1;
    let s = s2.sqrt();
    let ejku = Complex::new((k1 * u1).cos(), -(k1 * u1).sin());
    let k1c = -i1 - ejku * (m * r1 / (rr * s));
    let k2c = i2x3
        + Complex::new(0.0, k1) * ejku * (m * m * r1s / (rr * rr * s))
        + ejku * (m * r1 * (s2 * beta2 * r1s / (rr * rr) + 2.0 + m * r1 * u1 / rr) / (rr * s2 * s));
    let k10 = -1.0 - x0 / rr;
    let k20 = 2.0 + x0 * (2.0 + beta2 * r1s / (rr * rr)) / rr;
    (-(k1c * ph0 - k10), -(k2c * ph0 - k20))
}

/// The steady kernel parts `(K10, K20)` and the full `(K1, K2)` at the same point, for tests.
pub fn full_and_steady(fit: &Fit, x0: f64, r1: f64, k: f64, mach: f64) -> ((C64, C64), (f64, f64)) {
    let beta2 = 1.0 - mach * mach;
    let rr = (x0 * x0 + beta2 * r1 * r1).sqrt();
    let k10 = -1.0 - x0 / rr;
    let k20 = 2.0 + x0 * (2.0 + beta2 * r1 * r1 / (rr * rr)) / rr;
    let (p1, p2) = incremental(fit, x0, r1, k, mach);
    let ph0 = Complex::new((k * x0).cos(), (k * x0).sin());
    // P = −(K e^{−ikx0} − K0)  =>  K = (K0 − P) e^{ikx0}
    (((Complex::new(k10, 0.0) - p1) * ph0, (Complex::new(k20, 0.0) - p2) * ph0), (k10, k20))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Simpson quadrature of the oscillatory integrals I1, I2 (reference).
    fn i12_quadrature(u1: f64, k1: f64) -> (C64, C64) {
        // substitute u = u1 + t/(1−t)... simpler: integrate to a large U with fine steps
        let upper = u1.max(0.0) + 4000.0;
        let n = 2_000_000usize;
        let h = (upper - u1) / n as f64;
        let mut s1 = Complex::new(0.0, 0.0);
        let mut s2 = Complex::new(0.0, 0.0);
        for i in 0..=n {
            let u = u1 + i as f64 * h;
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let e = Complex::new((k1 * u).cos(), -(k1 * u).sin());
            let q = 1.0 + u * u;
            s1 += e * (w / (q * q.sqrt()));
            s2 += e * (w / (q * q * q.sqrt()));
        }
        (s1 * (h / 3.0), s2 * (h / 3.0))
    }

    #[test]
    fn exponential_fits_of_g() {
        let mut worst_d: f64 = 0.0;
        let mut worst_l: f64 = 0.0;
        for i in 0..=20000 {
            let u = i as f64 * 0.005;
            worst_d = worst_d.max((IntegralApprox::Desmarais.g_fit(u) - g_exact(u)).abs());
            worst_l = worst_l.max((IntegralApprox::Laschka.g_fit(u) - g_exact(u)).abs());
        }
        // measured: 2.53e-5 (at u = 0.58) and 1.34e-3 (at u = 15.4)
        assert!(worst_d < 3e-5, "Desmarais max error {worst_d}");
        assert!(worst_l < 2e-3, "Laschka max error {worst_l}");
        assert!(worst_d < worst_l / 40.0, "Desmarais {worst_d} vs Laschka {worst_l}");
    }

    #[test]
    fn integrals_against_quadrature() {
        let fit = Fit::new(IntegralApprox::Desmarais);
        for &(u1, k1) in &[(0.0, 0.5), (0.7, 0.2), (3.0, 1.5), (-0.8, 0.4), (-5.0, 0.05), (12.0, 2.0)] {
            let (a1, a2x3) = integrals(&fit, u1, k1);
            let (q1, q2) = i12_quadrature(u1, k1);
            let (l1, l2x3) = integrals(&Fit::new(IntegralApprox::Laschka), u1, k1);
            eprintln!(
                "u1 {u1} k1 {k1}: Desmarais {:.2e} {:.2e}  Laschka {:.2e} {:.2e}",
                (a1 - q1).norm(),
                (a2x3 - q2 * 3.0).norm(),
                (l1 - q1).norm(),
                (l2x3 - q2 * 3.0).norm()
            );
            // the fit error of g (< 3e-5) enters I1 times k1 and 3 I2 times k1 and k1²
            let tol = 3e-5 * (1.0 + k1 + k1 * k1) * 2.0;
            assert!((a1 - q1).norm() < tol, "I1({u1}, {k1}): {a1} vs {q1}");
            assert!((a2x3 - q2 * 3.0).norm() < tol, "3 I2({u1}, {k1}): {a2x3} vs {}", q2 * 3.0);
        }
    }

    #[test]
    fn kernel_tends_to_the_steady_kernel() {
        let fit = Fit::new(IntegralApprox::Desmarais);
        for &m in &[0.0, 0.5, 0.9] {
            for &(x0, r1) in &[(0.3, 0.2), (-0.4, 0.1), (2.0, 0.05), (0.01, 1.0), (-3.0, 2.0)] {
                let ((k1, k2), (k10, k20)) = full_and_steady(&fit, x0, r1, 1e-9, m);
                assert!((k1 - k10).norm() < 1e-5, "M {m} x0 {x0} r1 {r1}: K1 {k1} vs {k10}");
                assert!((k2 - k20).norm() < 1e-5, "M {m} x0 {x0} r1 {r1}: K2 {k2} vs {k20}");
            }
        }
    }

    #[test]
    fn limit_on_the_streamwise_line() {
        let fit = Fit::new(IntegralApprox::Desmarais);
        for &m in &[0.0, 0.5] {
            let (x0, k) = (0.7, 2.0);
            let (p1a, p2a) = incremental(&fit, x0, 0.0, k, m);
            let (p1b, p2b) = incremental(&fit, x0, 1e-7, k, m);
            assert!((p1a - p1b).norm() < 1e-5, "{p1a} {p1b}");
            assert!((p2a - p2b).norm() < 1e-4, "{p2a} {p2b}");
            let (p1c, _) = incremental(&fit, -x0, 1e-7, k, m);
            assert!(p1c.norm() < 1e-5, "{p1c}");
        }
    }
}
