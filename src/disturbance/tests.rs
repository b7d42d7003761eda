//! Statistical tests of the turbulence generator against the analytic spectra: long-run variance,
//! Welch spectra in log-spaced bands, and the dt-independence of the exact discretisation
//! contrasted with a naive one. The reference spectra are written out here from the MIL-F-8785C
//! formulas, independently of `shaping`: for von Kármán the exact (irrational) spectrum, which
//! the generator's rational approximation follows to 0.4 % over the tested band.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};

use super::normal::NormalStream;
use super::shaping::realise;
use super::vanloan::discretise;
use super::{PerAxis, Turbulence, TurbulenceAxis, TurbulenceModel, TurbulenceSpec};

const AIRSPEED_M_S: f64 = 50.0;
const SIGMA_M_S: f64 = 2.0;

/// Reference one-sided spatial spectrum, m²/s² per rad/m: the Dryden and the exact von Kármán
/// spectra of MIL-F-8785C.
fn reference_spectrum(model: TurbulenceModel, axis: TurbulenceAxis, l: f64, omega_rad_m: f64) -> f64 {
    let s2 = SIGMA_M_S * SIGMA_M_S;
    let x = l * omega_rad_m;
    let x2 = x * x;
    let y2 = 1.339 * 1.339 * x2;
    match (model, axis) {
        (TurbulenceModel::Dryden, TurbulenceAxis::U) => s2 * 2.0 * l / PI / (1.0 + x2),
        (TurbulenceModel::Dryden, _) => s2 * l / PI * (1.0 + 3.0 * x2) / ((1.0 + x2) * (1.0 + x2)),
        (TurbulenceModel::VonKarman, TurbulenceAxis::U) => s2 * 2.0 * l / PI / (1.0 + y2).powf(5.0 / 6.0),
        (TurbulenceModel::VonKarman, _) => s2 * l / PI * (1.0 + 8.0 / 3.0 * y2) / (1.0 + y2).powf(11.0 / 6.0),
    }
}

/// One-sided temporal spectrum per rad/s of the continuous process, Φ(ω) = Φ(Ω = ω/V)/V.
fn continuous_psd(model: TurbulenceModel, axis: TurbulenceAxis, l: f64, omega: f64) -> f64 {
    reference_spectrum(model, axis, l, omega / AIRSPEED_M_S) / AIRSPEED_M_S
}

/// One-sided spectrum per rad/s of the exactly sampled process: the continuous one folded about
/// multiples of the sampling frequency, Σₘ Φ(|ω + m ωₛ|), |m| ≤ 400. The omitted tail falls as
/// m^(−2) (Dryden) or m^(−5/3) (von Kármán): below 1e-3 of the total, resp. below 2 % in the
/// top band, where the images m = 0 and m = −1 are of the same size; and the generator's filter
/// itself rolls off as Ω^(−2) above LΩ ≈ 2·10⁵ (|m| ≳ 160 here), which makes its true tail smaller
/// still. Both are small against the 10 % bound.
fn aliased_psd(model: TurbulenceModel, axis: TurbulenceAxis, l: f64, omega: f64, dt: f64) -> f64 {
    let omega_s = 2.0 * PI / dt;
    (-400..=400).map(|m| continuous_psd(model, axis, l, (omega + m as f64 * omega_s).abs())).sum()
}

/// In-place iterative radix-2 FFT of (re, im), length a power of two, with the twiddle factors
/// e^{−2πik/n}, k < n/2, given in `twiddle`. `while` loops rather than range iterators keep it
/// fast in the unoptimised test build.
fn fft(re: &mut [f64], im: &mut [f64], twiddle: &[(f64, f64)]) {
    let n = re.len();
    let (mut i, mut j) = (1, 0);
    while i < n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            (re[i], re[j]) = (re[j], re[i]);
            (im[i], im[j]) = (im[j], im[i]);
        }
        i += 1;
    }
    let mut len = 2;
    while len <= n {
        let (half, stride) = (len / 2, n / len);
        let mut start = 0;
        while start < n {
            let mut k = 0;
            while k < half {
                let (c, s) = twiddle[k * stride];
                let (a, b) = (start + k, start + k + half);
                let tr = re[b] * c - im[b] * s;
                let ti = re[b] * s + im[b] * c;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
                k += 1;
            }
            start += len;
        }
        len <<= 1;
    }
}

/// Welch one-sided PSD per rad/s at bins k = 0..m/2 (bin k at ω = k ωₛ/m): Hann window, segments
/// of `m` samples with 50 % overlap, no detrending (the process has zero mean).
fn welch(x: &[f64], m: usize, dt: f64) -> Vec<f64> {
    let window: Vec<f64> = (0..m).map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / m as f64).cos()).collect();
    let power: f64 = window.iter().map(|w| w * w).sum();
    let twiddle: Vec<(f64, f64)> = (0..m / 2)
        .map(|k| {
            let (s, c) = (-2.0 * PI * k as f64 / m as f64).sin_cos();
            (c, s)
        })
        .collect();
    let mut psd = vec![0.0; m / 2 + 1];
    let mut segments = 0;
    let (mut re, mut im) = (vec![0.0; m], vec![0.0; m]);
    let mut start = 0;
    while start + m <= x.len() {
        re.copy_from_slice(&x[start..start + m]);
        im.fill(0.0);
        let mut i = 0;
        while i < m {
            re[i] *= window[i];
            i += 1;
        }
        fft(&mut re, &mut im, &twiddle);
        let mut k = 0;
        while k <= m / 2 {
            psd[k] += re[k] * re[k] + im[k] * im[k];
            k += 1;
        }
        segments += 1;
        start += m / 2;
    }
    // Two-sided density per Hz is dt |X|²/Σw²; one-sided doubles it, per rad/s divides by 2π.
    psd.iter().map(|p| p / segments as f64 * 2.0 * dt / (power * 2.0 * PI)).collect()
}

fn generate(model: TurbulenceModel, l: f64, dt: f64, n: usize, seed: u64) -> [Vec<f64>; 3] {
    let spec = TurbulenceSpec {
        model,
        sigma_m_s: PerAxis::splat(SIGMA_M_S),
        scale_length_m: PerAxis::splat(l),
        airspeed_m_s: AIRSPEED_M_S,
        seed,
        axes: PerAxis { u: true, v: false, w: true },
    };
    let mut t = Turbulence::new(spec, dt).unwrap();
    let (mut u, mut w) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let g = t.step();
        u.push(g.u_m_s);
        w.push(g.w_m_s);
    }
    [u, Vec::new(), w]
}

fn mean_square(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64
}

/// Variance ratio of the realised filter (1 for Dryden; the von Kármán approximation's, stated in
/// `shaping`).
fn variance_ratio(model: TurbulenceModel, axis: TurbulenceAxis) -> f64 {
    match (model, axis) {
        (TurbulenceModel::Dryden, _) => 1.0,
        (TurbulenceModel::VonKarman, TurbulenceAxis::U) => 1.00056,
        (TurbulenceModel::VonKarman, _) => 1.00028,
    }
}

/// A long run of `model`, u and w: 2²² samples at dt = 0.01 s, V = 50 m/s, L = 100 m
/// (T = L/V = 2 s), σ = 2 m/s.
///
/// Variance: the sample variance of a Gaussian process over a record T_rec has relative standard
/// deviation √(2 T_e / T_rec) with T_e = π ∫ Φ(ω)² dω / σ⁴ (T for Dryden u, 5T/8 for Dryden w,
/// 0.93 T and 0.58 T for the von Kármán u and w filters); T_rec = 41 943 s gives 0.98 % at most,
/// so the 5 % tolerance is at least 5 standard deviations, while any factor-of-2, π or √3 error
/// is 13 % or more.
///
/// Spectrum: Welch with 4096-sample Hann segments (2047 segments), averaged over log-spaced
/// bands (4 per decade) across the two decades below Nyquist, ω_N/100 to ω_N. The reference is
/// the analytic spectrum folded about the sampling frequency, which is exactly what the sampled
/// process has; the unfolded continuous spectrum lies up to 40 % below it in the top band
/// (printed), so comparing against it would need the top band dropped. Each band's estimate has a
/// relative standard deviation of ~1 % (≥ 16 bins of ~2.3 % each, neighbours correlated through
/// the window), and the Hann leakage bias at the lowest band (ω T ≈ 6, slope −2) is below 1 %, so
/// 10 % is a safe bound.
fn check_long_run(model: TurbulenceModel, seed: u64) {
    let (l, dt, n, m) = (100.0, 0.01, 1 << 22, 4096);
    let omega_n = PI / dt;
    let bands = 8;
    {
        let records = generate(model, l, dt, n, seed);
        for axis in [TurbulenceAxis::U, TurbulenceAxis::W] {
            let x = &records[axis.index()];
            let expected = SIGMA_M_S * SIGMA_M_S * variance_ratio(model, axis);
            let variance_error = mean_square(x) / expected - 1.0;
            eprintln!("{model:?} {axis:?}: variance error {:+.2} %", 100.0 * variance_error);
            assert!(variance_error.abs() < 0.05, "{model:?} {axis:?}: variance error {variance_error}");

            let psd = welch(x, m, dt);
            let omega_bin = 2.0 * PI / (m as f64 * dt);
            let (mut worst, mut worst_unfolded) = (0.0f64, 0.0f64);
            for b in 0..bands {
                let lo = omega_n / 100.0 * 10f64.powf(b as f64 / 4.0);
                let hi = omega_n / 100.0 * 10f64.powf((b + 1) as f64 / 4.0);
                let bins: Vec<usize> =
                    (1..m / 2).filter(|&k| (k as f64 * omega_bin) >= lo && (k as f64 * omega_bin) < hi).collect();
                let band = |f: &dyn Fn(usize) -> f64| bins.iter().map(|&k| f(k)).sum::<f64>() / bins.len() as f64;
                let estimate = band(&|k| psd[k]);
                let folded = band(&|k| aliased_psd(model, axis, l, k as f64 * omega_bin, dt));
                let continuous = band(&|k| continuous_psd(model, axis, l, k as f64 * omega_bin));
                let error = estimate / folded - 1.0;
                worst = if error.abs() > worst.abs() { error } else { worst };
                let unfolded = continuous / folded - 1.0;
                worst_unfolded = if unfolded.abs() > worst_unfolded.abs() { unfolded } else { worst_unfolded };
                assert!(error.abs() < 0.10, "{model:?} {axis:?} band {lo:.2}..{hi:.2} rad/s: error {error}");
            }
            eprintln!(
                "{model:?} {axis:?}: worst band PSD error {:+.2} %; continuous vs sampled spectrum up to {:+.1} %",
                100.0 * worst,
                100.0 * worst_unfolded
            );
        }
    }
}

#[test]
fn dryden_long_run_matches_the_analytic_spectrum() {
    check_long_run(TurbulenceModel::Dryden, 1);
}

#[test]
fn von_karman_long_run_matches_the_exact_spectrum() {
    check_long_run(TurbulenceModel::VonKarman, 2);
}

/// Stationary variance of x_{k+1} = Φ x_k + w_k, E[w wᵀ] = Q, from the discrete Lyapunov
/// equation solved as an n²×n² linear system (independent of the doubling used by the generator).
fn discrete_lyapunov(phi: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let n = phi.nrows();
    let mut k = DMatrix::<f64>::identity(n * n, n * n);
    for i in 0..n {
        for j in 0..n {
            for a in 0..n {
                for b in 0..n {
                    // vec(Φ P Φᵀ) = (Φ ⊗ Φ) vec(P), column-major vec.
                    k[(i + n * j, a + n * b)] -= phi[(i, a)] * phi[(j, b)];
                }
            }
        }
    }
    let rhs = DVector::<f64>::from_iterator(n * n, q.iter().copied());
    let p = k.lu().solve(&rhs).unwrap();
    DMatrix::from_iterator(n, n, p.iter().copied())
}

/// Deterministic form of the dt-independence: the discrete Lyapunov variance of the exact
/// (Φ, Q_d) equals σ² × the variance ratio at dt = 1 ms and 10 ms for every filter (1e-6
/// relative: the n²×n² system has condition ~T/dt), while forward Euler driven by unit-variance
/// noise, Φ = I + A dt, Q = π dt² B Bᵀ, gives a variance proportional to dt (σ² dt for the
/// first-order u filter, within the O(dt/T) Euler error of 3 %).
#[test]
fn exact_discretisation_keeps_the_variance_for_any_dt() {
    let l = 10.0;
    for model in [TurbulenceModel::Dryden, TurbulenceModel::VonKarman] {
        for axis in TurbulenceAxis::ALL {
            let r = realise(model, axis, SIGMA_M_S, l, AIRSPEED_M_S);
            let w = &r.b * r.b.transpose() * PI;
            for dt in [1e-3, 1e-2] {
                let d = discretise(&r.a, &w, dt).unwrap();
                let p = discrete_lyapunov(&d.transition, &d.noise_covariance);
                let ratio = (r.c.transpose() * p * &r.c)[0] / (SIGMA_M_S * SIGMA_M_S);
                let expected = variance_ratio(model, axis);
                assert!((ratio - expected).abs() < 2e-5, "{model:?} {axis:?} dt = {dt}: {ratio}");
            }
        }
    }
    let r = realise(TurbulenceModel::Dryden, TurbulenceAxis::U, SIGMA_M_S, l, AIRSPEED_M_S);
    for dt in [1e-3, 1e-2] {
        let phi = DMatrix::identity(r.order, r.order) + &r.a * dt;
        let q = &r.b * r.b.transpose() * (PI * dt * dt);
        let ratio = (r.c.transpose() * discrete_lyapunov(&phi, &q) * &r.c)[0] / (SIGMA_M_S * SIGMA_M_S);
        assert!((ratio / dt - 1.0).abs() < 0.03, "naive Euler at dt = {dt}: variance ratio {ratio}");
    }
}

/// The same contrast on generated samples, Dryden u with L = 10 m (T = 0.2 s). Exact: 2²¹
/// samples at 1 ms and 10 ms, 10 486 and 104 858 correlation times, relative standard
/// deviation of the variance 1.4 % and 0.44 %, tolerance 5 %. Naive forward Euler with the same
/// unit-variance normals: variance σ² dt (0.1 % and 1 % of σ²), checked to 10 %; with the noise
/// rescaled to variance 1/dt it recovers σ² to within its O(dt/T) error plus sampling, 7 %.
#[test]
fn exact_discretisation_keeps_the_sample_variance_and_naive_euler_does_not() {
    let (l, n) = (10.0, 1 << 21);
    let r = realise(TurbulenceModel::Dryden, TurbulenceAxis::U, SIGMA_M_S, l, AIRSPEED_M_S);
    let (a, b, c) = (r.a[(0, 0)], r.b[0], r.c[0]);
    let s2 = SIGMA_M_S * SIGMA_M_S;
    for dt in [1e-3, 1e-2] {
        let x = &generate(TurbulenceModel::Dryden, l, dt, n, 9)[0];
        let exact = mean_square(x) / s2;
        let naive = |noise_scale: f64| {
            let mut normals = NormalStream::new(9, 0);
            let mut state = 0.0;
            let y: Vec<f64> = (0..n)
                .map(|_| {
                    let y = c * state;
                    state += dt * (a * state + b * PI.sqrt() * noise_scale * normals.sample());
                    y
                })
                .collect();
            mean_square(&y[n / 16..]) / s2
        };
        let (unit, rescaled) = (naive(1.0), naive(1.0 / dt.sqrt()));
        eprintln!(
            "dt = {dt}: exact {exact:.4} σ², naive unit-variance {unit:.5} σ², naive 1/dt-variance {rescaled:.4} σ²"
        );
        assert!((exact - 1.0).abs() < 0.05, "exact at dt = {dt}: {exact}");
        assert!((unit / dt - 1.0).abs() < 0.10, "naive at dt = {dt}: {unit}");
        assert!((rescaled - 1.0).abs() < 0.07, "rescaled naive at dt = {dt}: {rescaled}");
    }
}
