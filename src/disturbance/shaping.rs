//! Dryden and von Kármán turbulence spectra (MIL-F-8785C §3.7, MIL-HDBK-1797 §4.9) and the
//! rational shaping filters that realise them from white noise.
//!
//! # Spectrum convention
//! Spectra are **one-sided in spatial frequency** Ω (rad/m): σ² = ∫₀^∞ Φ(Ω) dΩ, the MIL-F-8785C
//! form. At airspeed V the temporal frequency is ω = V Ω (rad/s) and the one-sided temporal
//! spectrum is Φ(ω) = Φ(Ω)/V, σ² = ∫₀^∞ Φ(ω) dω. The shaping filters H(s) below give
//! Φ(ω) = |H(iω)|² when driven by white noise of **unit one-sided spectrum per rad/s**, which is
//! white noise of autocovariance E[n(t) n(t+τ)] = π δ(τ) (two-sided intensity π); the generator
//! in [`super::turbulence`] drives them so, and its output variance is σ² (times the variance
//! ratio of the approximation, for von Kármán).
//!
//! Scale lengths are those of MIL-F-8785C, which writes the lateral and vertical spectra with the
//! full scale lengths L_v and L_w. MIL-HDBK-1797 writes the same spectra with half lengths
//! (its L_v and L_w are half of these, hence its 2.678 = 2 × 1.339 in the von Kármán forms), so
//! the 1797 statement "L_u = 2 L_v = 2 L_w" is this module's L_u = L_v = L_w.
//!
//! # Dryden
//! Φ_u(Ω) = σ_u² (2 L_u/π) / (1 + (L_u Ω)²),
//! Φ_v,w(Ω) = σ² (L/π) (1 + 3 (L Ω)²) / (1 + (L Ω)²)², with T = L/V:
//! H_u(s) = σ_u √(2 L_u/(π V)) / (1 + T s),
//! H_v,w(s) = σ √(L/(π V)) (1 + √3 T s) / (1 + T s)².
//! These are exact: the filter spectrum is the Dryden spectrum.
//!
//! # Von Kármán
//! Φ_u(Ω) = σ_u² (2 L_u/π) / (1 + (1.339 L_u Ω)²)^(5/6),
//! Φ_v,w(Ω) = σ² (L/π) (1 + (8/3)(1.339 L Ω)²) / (1 + (1.339 L Ω)²)^(11/6).
//! With y = 1.339 L Ω both are one irrational factor times rational ones:
//! Φ_u ∝ |F(iy)|², Φ_v,w ∝ |1 + i√(8/3) y|² / |1 + iy|² · |F(iy)|², F(s) = (1 + s)^(−5/6).
//! F is realised by a cascade of first-order lead–lag sections (a recursive pole–zero
//! approximation of a fractional power, Oustaloup's construction), with the pole and zero positions
//! then optimised for the smallest worst PSD error:
//! F(s) ≈ Π_{k=1}^{8} (1 + s/z_k)/(1 + s/p_k) · 1/(1 + s/p_9),
//! p = 1.07777, 3.6896, 17.4754, 82.1766, 390.146, 1879.54, 9079.18, 44160.6, 239408,
//! z = 2.87454, 13.4664, 63.5444, 300.454, 1445.89, 6981.73, 33879.5, 175260 (in y).
//! Between consecutive pole–zero pairs the slope averages −5/3 in the PSD, so the filter follows
//! the exact Ω^(−5/3) roll-off across five decades above the knee; above y ≈ 2·10⁵ it falls as
//! Ω^(−2). Measured against the exact spectrum ([`spectrum_fit`], recomputed by this module's tests):
//!
//! | axis | states | max PSD error, 0.001 ≤ LΩ ≤ 10⁵ | variance ratio |
//! |------|--------|--------------------------------|----------------|
//! | u    | 9      | +0.390 % (at LΩ ≈ 3.47)        | 1.00056        |
//! | v, w | 10     | +0.390 % (at LΩ ≈ 3.47)        | 1.00028        |
//!
//! LΩ = 10⁵ is far above any sampled band in use: at the 1 kHz plant rate, V = 50 m/s and the
//! smallest MIL-F-8785C scale length of interest (L ≈ 30 m near the ground) the Nyquist frequency
//! is at LΩ ≈ 1900. The three-state published approximation (MATLAB's Aerospace Blockset,
//! Campbell's Ω^(−2) family) is within 4.5 % only up to LΩ ≈ 10 and 36 % off at LΩ = 100, which is
//! where the structural modes of a small aircraft sit (a 3 Hz mode at 50 m/s and L = 533 m is
//! LΩ ≈ 200): too coarse for aeroservoelastic work. The exact von Kármán spectrum with the rounded
//! constant 1.339 itself integrates to 0.99999 σ².
//!
//! # Realisation
//! Every filter is gain × a cascade of sections (1 + s̃/z)/(1 + s̃/p) in s̃ = T s, T = L/V, a
//! pure pole being z = ∞. The first section is a pure pole, so the cascade is strictly proper:
//! no feed-through D, the gust output is C x and the sampled output needs no white-noise term.
//! Each section is scaled on its own (state = input through 1/(1 + s̃/p)), so the realisation is
//! well conditioned although the poles span five decades; the exact discretisation
//! ([`super::vanloan`]) handles the fast poles (their states decorrelate within a step).
//!
//! # Relative degree and feed-through
//! Every filter has relative degree 1 ([`relative_degree`]): C B ≠ 0, so the derivative of the
//! gust, C A x + C B n, contains the white noise itself and is not a defined signal; only gust
//! velocities are produced.

use nalgebra::{DMatrix, DVector};

use super::{TurbulenceAxis, TurbulenceModel};

/// Largest number of states of a realised filter (the von Kármán v and w filters).
pub const FILTER_STATES: usize = 10;

/// Largest L·Ω over which [`SpectrumFit::max_psd_error`] is measured.
pub const L_OMEGA_MAX: f64 = 1e5;

/// How closely a shaping filter reproduces its exact spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumFit {
    /// Relative PSD error (filter / exact − 1) of largest magnitude for 0.001 ≤ L·Ω ≤ [`L_OMEGA_MAX`].
    pub max_psd_error: f64,
    /// Variance of the filter output over σ².
    pub variance_ratio: f64,
}

/// Fit of the von Kármán u filter (computed offline on a 400 001-point log grid and by a
/// log-spaced trapezoid integral; recomputed by this module's tests).
pub const VON_KARMAN_U_FIT: SpectrumFit = SpectrumFit { max_psd_error: 0.00390, variance_ratio: 1.00056 };
/// Fit of the von Kármán v and w filters (same method).
pub const VON_KARMAN_VW_FIT: SpectrumFit = SpectrumFit { max_psd_error: 0.00390, variance_ratio: 1.00028 };
/// The Dryden filters are exact.
pub const DRYDEN_FIT: SpectrumFit = SpectrumFit { max_psd_error: 0.0, variance_ratio: 1.0 };

/// How well the filter for `model` and `axis` reproduces the exact spectrum.
pub fn spectrum_fit(model: TurbulenceModel, axis: TurbulenceAxis) -> SpectrumFit {
    match (model, axis) {
        (TurbulenceModel::Dryden, _) => DRYDEN_FIT,
        (TurbulenceModel::VonKarman, TurbulenceAxis::U) => VON_KARMAN_U_FIT,
        (TurbulenceModel::VonKarman, _) => VON_KARMAN_VW_FIT,
    }
}

/// One section (1 + s̃/zero)/(1 + s̃/pole) in s̃ = T s; `zero` = ∞ for a pure pole.
#[derive(Debug, Clone, Copy)]
struct Section {
    pole: f64,
    zero: f64,
}

const fn pole(p: f64) -> Section {
    Section { pole: p, zero: f64::INFINITY }
}

/// The von Kármán constant 1.339 and the approximation of F(s) = (1 + s)^(−5/6) in y (module doc).
const VK_A: f64 = 1.339;
const VK_POLES: [f64; 8] = [1.07777, 3.6896, 17.4754, 82.1766, 390.146, 1879.54, 9079.18, 44160.6];
const VK_ZEROS: [f64; 8] = [2.87454, 13.4664, 63.5444, 300.454, 1445.89, 6981.73, 33879.5, 175260.0];
const VK_LAST_POLE: f64 = 239408.0;

/// Shape of one filter: H = σ √(k L/(π V)) Π sections(s̃), the first section a pure pole.
struct Shape {
    /// k: 2 for u, 1 for v and w.
    k: f64,
    sections: [Section; FILTER_STATES],
    order: usize,
}

const SQRT_3: f64 = 1.732_050_807_568_877_2;

fn shape(model: TurbulenceModel, axis: TurbulenceAxis) -> Shape {
    let mut sections = [pole(1.0); FILTER_STATES];
    let (k, order) = match (model, axis) {
        (TurbulenceModel::Dryden, TurbulenceAxis::U) => (2.0, 1),
        (TurbulenceModel::Dryden, _) => {
            // (1 + √3 s̃)/(1 + s̃)²
            sections[1] = Section { pole: 1.0, zero: 1.0 / SQRT_3 };
            (1.0, 2)
        }
        (TurbulenceModel::VonKarman, axis) => {
            sections[0] = pole(VK_LAST_POLE / VK_A);
            for i in 0..VK_POLES.len() {
                sections[1 + i] = Section { pole: VK_POLES[i] / VK_A, zero: VK_ZEROS[i] / VK_A };
            }
            let n = 1 + VK_POLES.len();
            if axis == TurbulenceAxis::U {
                (2.0, n)
            } else {
                // (1 + √(8/3) y)/(1 + y), y = 1.339 s̃
                sections[n] = Section { pole: 1.0 / VK_A, zero: 1.0 / (VK_A * (8.0f64 / 3.0).sqrt()) };
                (1.0, n + 1)
            }
        }
    };
    Shape { k, sections, order }
}

/// Relative degree (poles minus zeros) of the filter for `model` and `axis`.
pub fn relative_degree(model: TurbulenceModel, axis: TurbulenceAxis) -> usize {
    let s = shape(model, axis);
    s.sections[..s.order].iter().filter(|c| c.zero.is_infinite()).count()
}

/// Exact one-sided spatial spectrum Φ(Ω), m²/s² per rad/m, of `model` on `axis` at spatial
/// frequency `omega_rad_m` (formulas in the module docs).
pub fn spectrum_m2_s2_per_rad_m(
    model: TurbulenceModel,
    axis: TurbulenceAxis,
    sigma_m_s: f64,
    scale_length_m: f64,
    omega_rad_m: f64,
) -> f64 {
    use std::f64::consts::PI;
    let (s2, l) = (sigma_m_s * sigma_m_s, scale_length_m);
    let x = l * omega_rad_m;
    match (model, axis) {
        (TurbulenceModel::Dryden, TurbulenceAxis::U) => s2 * (2.0 * l / PI) / (1.0 + x * x),
        (TurbulenceModel::Dryden, _) => s2 * (l / PI) * (1.0 + 3.0 * x * x) / ((1.0 + x * x) * (1.0 + x * x)),
        (TurbulenceModel::VonKarman, TurbulenceAxis::U) => {
            let y = 1.339 * x;
            s2 * (2.0 * l / PI) / libm::pow(1.0 + y * y, 5.0 / 6.0)
        }
        (TurbulenceModel::VonKarman, _) => {
            let y = 1.339 * x;
            s2 * (l / PI) * (1.0 + 8.0 / 3.0 * y * y) / libm::pow(1.0 + y * y, 11.0 / 6.0)
        }
    }
}

/// One-sided spatial spectrum, m²/s² per rad/m, that the shaping filter for `model` on `axis`
/// actually produces (equal to [`spectrum_m2_s2_per_rad_m`] for Dryden).
pub fn filter_spectrum_m2_s2_per_rad_m(
    model: TurbulenceModel,
    axis: TurbulenceAxis,
    sigma_m_s: f64,
    scale_length_m: f64,
    omega_rad_m: f64,
) -> f64 {
    let s = shape(model, axis);
    let x = scale_length_m * omega_rad_m;
    let gain2: f64 = s.sections[..s.order]
        .iter()
        .map(|c| (1.0 + (x / c.zero) * (x / c.zero)) / (1.0 + (x / c.pole) * (x / c.pole)))
        .product();
    sigma_m_s * sigma_m_s * s.k * scale_length_m / std::f64::consts::PI * gain2
}

/// State-space realisation (A, B, C) of a shaping filter: ẋ = A x + B n, y = C x.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Realisation {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub c: DVector<f64>,
    /// Number of states (≤ [`FILTER_STATES`]).
    pub order: usize,
}

/// Cascade realisation of the filter for `model` on `axis`, in time (s), for intensity
/// `sigma_m_s`, scale length `scale_length_m` and airspeed `airspeed_m_s` (all validated by the
/// caller). Section i has state x_i = u_i/(1 + T s/p_i) and output y_i = D_i u_i + (1 − D_i) x_i,
/// D_i = p_i/z_i, with u_0 = n and u_{i+1} = y_i; so ẋ_i = (p_i/T)(u_i − x_i), and u_i is a
/// linear combination of the earlier states (the first section is a pure pole, so n reaches only
/// x_0 and the output has no feed-through).
pub(super) fn realise(
    model: TurbulenceModel,
    axis: TurbulenceAxis,
    sigma_m_s: f64,
    scale_length_m: f64,
    airspeed_m_s: f64,
) -> Realisation {
    let s = shape(model, axis);
    let n = s.order;
    let t_s = scale_length_m / airspeed_m_s;
    let gain = sigma_m_s * (s.k * scale_length_m / (std::f64::consts::PI * airspeed_m_s)).sqrt();
    let mut a = DMatrix::zeros(n, n);
    let mut b = DVector::zeros(n);
    // u_i as (coefficients over the states, coefficient of n).
    let (mut u, mut u_n) = (DVector::<f64>::zeros(n), 1.0);
    for (i, c) in s.sections[..n].iter().enumerate() {
        let rate = c.pole / t_s;
        for j in 0..n {
            a[(i, j)] = rate * u[j];
        }
        a[(i, i)] -= rate;
        b[i] = rate * u_n;
        let d = c.pole / c.zero;
        u *= d;
        u[i] += 1.0 - d;
        u_n *= d;
    }
    debug_assert_eq!(u_n, 0.0, "the first section is a pure pole");
    Realisation { a, b, c: u * gain, order: n }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Complex;

    const MODELS: [TurbulenceModel; 2] = [TurbulenceModel::Dryden, TurbulenceModel::VonKarman];

    /// ∫₀^∞ f(Ω) dΩ by the trapezoid rule in ln Ω over Ω = e^-30 .. e^30 (60 000 points): the
    /// integrands are smooth and decay at both ends, so the rule converges geometrically and the
    /// result is good to ~1e-9, well inside the 1e-6 used below.
    fn integral(f: impl Fn(f64) -> f64) -> f64 {
        let (lo, hi, n) = (-30.0f64, 30.0f64, 60_000);
        let h = (hi - lo) / n as f64;
        (0..=n)
            .map(|i| {
                let x = (lo + i as f64 * h).exp();
                let w = if i == 0 || i == n { 0.5 } else { 1.0 };
                w * f(x) * x
            })
            .sum::<f64>()
            * h
    }

    /// The spectra integrate to σ² (Dryden exactly; the exact von Kármán with 1.339 to 0.99999),
    /// and the filter spectra to σ² times the stated variance ratio (stated to 5 digits).
    #[test]
    fn spectra_integrate_to_the_variance() {
        let (sigma, l) = (2.0, 300.0);
        for model in MODELS {
            for axis in TurbulenceAxis::ALL {
                let exact = integral(|o| spectrum_m2_s2_per_rad_m(model, axis, sigma, l, o)) / (sigma * sigma);
                let filter = integral(|o| filter_spectrum_m2_s2_per_rad_m(model, axis, sigma, l, o)) / (sigma * sigma);
                let expected_exact = if model == TurbulenceModel::Dryden { 1.0 } else { 0.99999 };
                assert!((exact - expected_exact).abs() < 1e-5, "{model:?} {axis:?}: exact {exact}");
                let ratio = spectrum_fit(model, axis).variance_ratio;
                assert!((filter - ratio).abs() < 1e-5, "{model:?} {axis:?}: filter {filter} vs {ratio}");
            }
        }
    }

    /// Recomputes the stated von Kármán fit errors on a 400 001-point log grid over
    /// 0.001 ≤ LΩ ≤ 10⁵ (the stated values have 3 significant digits, hence 1e-5), and checks that
    /// the Dryden filters are the Dryden spectra (round-off).
    #[test]
    fn stated_fit_errors_hold() {
        for model in MODELS {
            for axis in TurbulenceAxis::ALL {
                let n = 400_000;
                let worst = (0..=n)
                    .map(|i| {
                        let x = 1e-3 * (L_OMEGA_MAX / 1e-3f64).powf(i as f64 / n as f64);
                        filter_spectrum_m2_s2_per_rad_m(model, axis, 1.0, 1.0, x)
                            / spectrum_m2_s2_per_rad_m(model, axis, 1.0, 1.0, x)
                            - 1.0
                    })
                    .fold(0.0f64, |m, e| if e.abs() > m.abs() { e } else { m });
                let fit = spectrum_fit(model, axis);
                let tol = if model == TurbulenceModel::Dryden { 1e-13 } else { 1e-5 };
                assert!((worst - fit.max_psd_error).abs() < tol, "{model:?} {axis:?}: {worst}");
            }
        }
    }

    /// The realisation reproduces the filter spectrum: V |C (iω − A)⁻¹ B|² = Φ_filter(ω/V) at
    /// frequencies across the whole band of the cascade (only rounding separates them: 1e-11
    /// relative with poles over five decades).
    #[test]
    fn realisation_matches_the_filter_spectrum() {
        let (sigma, l, v) = (1.7, 250.0, 60.0);
        for model in MODELS {
            for axis in TurbulenceAxis::ALL {
                let r = realise(model, axis, sigma, l, v);
                assert_eq!(r.order, r.a.nrows());
                assert!(r.order <= FILTER_STATES);
                for omega in [0.0, 0.01, 0.24, 1.0, 7.0, 90.0, 2.0e3, 5.0e4] {
                    let a = r.a.map(Complex::from);
                    let m = DMatrix::from_diagonal_element(r.order, r.order, Complex::new(0.0, omega)) - a;
                    let x = m.lu().solve(&r.b.map(Complex::from)).unwrap();
                    let h: Complex<f64> = r.c.map(Complex::from).dot(&x);
                    let got = v * h.norm_sqr();
                    let want = filter_spectrum_m2_s2_per_rad_m(model, axis, sigma, l, omega / v);
                    assert!((got - want).abs() <= 1e-11 * want, "{model:?} {axis:?} ω = {omega}: {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn every_filter_has_relative_degree_one() {
        for model in MODELS {
            for axis in TurbulenceAxis::ALL {
                assert_eq!(relative_degree(model, axis), 1);
                let r = realise(model, axis, 1.0, 100.0, 50.0);
                assert!(r.c.dot(&r.b) != 0.0, "C B = 0 would mean relative degree >= 2");
            }
        }
    }
}
