//! Exact discretisation of a linear system driven by continuous white noise (Van Loan, "Computing
//! integrals involving the matrix exponential", IEEE TAC 23(3), 1978), its stationary covariance,
//! and the positive semi-definite Cholesky factor used to sample the discrete noise.
//!
//! For ẋ = A x + n(t), E[n(t) n(τ)ᵀ] = W δ(t − τ), the samples x_k = x(k h) obey exactly
//! x_{k+1} = Φ x_k + w_k, Φ = e^{A h}, w_k ~ N(0, Q), Q = ∫₀^h e^{Aτ} W e^{Aᵀτ} dτ. Van Loan's block
//! exponential gives both: with M = [[−A, W], [0, Aᵀ]] h, e^M = [[·, F₁₂], [0, F₂₂]],
//! Φ = F₂₂ᵀ and Q = Φ F₁₂. The discrete sequence therefore has the continuous process's
//! covariance at every sample, for any h.
//!
//! The −A block grows like e^{‖A‖ h}, so the block exponential is taken only over a step
//! h/2^j with ‖A‖₁ h/2^j ≤ 1/2 and the interval is then doubled j times,
//! Φ(2t) = Φ(t)², Q(2t) = Q(t) + Φ(t) Q(t) Φ(t)ᵀ, which is exact algebra and never overflows.
//! The same doubling continued until Φ vanishes gives the stationary covariance
//! P = ∫₀^∞ e^{Aτ} W e^{Aᵀτ} dτ (the solution of A P + P Aᵀ + W = 0) for a stable A.

use nalgebra::DMatrix;

use super::{positive, DisturbanceError};

/// Exact one-step model of a sampled linear stochastic system.
#[derive(Debug, Clone, PartialEq)]
pub struct Discrete {
    /// State transition Φ = e^{A h}.
    pub transition: DMatrix<f64>,
    /// Covariance Q of the noise accumulated over one step.
    pub noise_covariance: DMatrix<f64>,
}

const CONTEXT: &str = "turbulence";

fn one_norm(a: &DMatrix<f64>) -> f64 {
    a.column_iter().map(|c| c.abs().sum()).fold(0.0, f64::max)
}

fn symmetric(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}

/// Van Loan's block exponential over a step `h_s` with ‖A‖₁ h small.
fn van_loan_step(a: &DMatrix<f64>, w: &DMatrix<f64>, h_s: f64) -> Discrete {
    let n = a.nrows();
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&(-a * h_s));
    m.view_mut((0, n), (n, n)).copy_from(&(w * h_s));
    m.view_mut((n, n), (n, n)).copy_from(&(a.transpose() * h_s));
    let e = m.exp();
    let transition: DMatrix<f64> = e.view((n, n), (n, n)).transpose();
    let f12: DMatrix<f64> = e.view((0, n), (n, n)).into_owned();
    let q = &transition * f12;
    Discrete { transition, noise_covariance: symmetric(q) }
}

fn doubled(d: &Discrete) -> Discrete {
    let phi = &d.transition;
    Discrete {
        transition: phi * phi,
        noise_covariance: symmetric(&d.noise_covariance + phi * &d.noise_covariance * phi.transpose()),
    }
}

fn check_finite(d: Discrete) -> Result<Discrete, DisturbanceError> {
    if d.transition.iter().chain(d.noise_covariance.iter()).all(|v| v.is_finite()) {
        Ok(d)
    } else {
        Err(DisturbanceError::Numerical { context: CONTEXT, message: "discretisation produced a non-finite matrix" })
    }
}

/// Exact discretisation of ẋ = A x + n, E[n nᵀ] = W δ, over a step `dt_s` > 0.
pub fn discretise(a: &DMatrix<f64>, w: &DMatrix<f64>, dt_s: f64) -> Result<Discrete, DisturbanceError> {
    positive(CONTEXT, "dt_s", dt_s)?;
    let norm = one_norm(a);
    let (mut base, mut doublings) = (dt_s, 0u32);
    while norm * base > 0.5 && doublings < 2100 {
        base *= 0.5;
        doublings += 1;
    }
    let mut d = van_loan_step(a, w, base);
    for _ in 0..doublings {
        d = doubled(&d);
    }
    check_finite(d)
}

/// Stationary covariance P of ẋ = A x + n, E[n nᵀ] = W δ, for a stable A (error otherwise).
pub fn stationary_covariance(a: &DMatrix<f64>, w: &DMatrix<f64>) -> Result<DMatrix<f64>, DisturbanceError> {
    const MAX_DOUBLINGS: usize = 200;
    let norm = one_norm(a);
    if !(norm.is_finite() && norm > 0.0) {
        return Err(DisturbanceError::Numerical { context: CONTEXT, message: "filter matrix is zero or non-finite" });
    }
    let mut d = check_finite(van_loan_step(a, w, 0.5 / norm))?;
    for _ in 0..MAX_DOUBLINGS {
        if d.transition.amax() < 1e-12 {
            return Ok(d.noise_covariance);
        }
        d = check_finite(doubled(&d))?;
    }
    Err(DisturbanceError::Numerical { context: CONTEXT, message: "filter is not stable (no stationary covariance)" })
}

/// Lower-triangular L with L Lᵀ = `m` for a symmetric positive semi-definite `m`. A pivot at or
/// below the round-off level of the largest diagonal entry is taken as zero and its column left
/// zero, so rank-deficient and nearly singular covariances (noise that enters one state of a
/// chain, over a short step) factor without failing.
pub fn psd_cholesky(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    let tolerance = 16.0 * f64::EPSILON * m.diagonal().amax();
    let mut l = DMatrix::zeros(n, n);
    for j in 0..n {
        let pivot = m[(j, j)] - (0..j).map(|k| l[(j, k)] * l[(j, k)]).sum::<f64>();
        if pivot <= tolerance {
            continue;
        }
        let d = pivot.sqrt();
        l[(j, j)] = d;
        for i in j + 1..n {
            l[(i, j)] = (m[(i, j)] - (0..j).map(|k| l[(i, k)] * l[(j, k)]).sum::<f64>()) / d;
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    /// First-order Ornstein–Uhlenbeck process ẋ = −x/T + n, E[n n] = q δ: closed forms
    /// Φ = e^{−h/T}, Q = q T/2 (1 − e^{−2h/T}), P = q T/2. Decoupled diagonal states, so all three
    /// are checked at once, including h ≫ T (the doubling path). Tolerance 1e-12 relative: the
    /// Padé exponential is accurate to a few ulps and each of the up to 7 doublings here at most
    /// doubles the relative error of Φ.
    #[test]
    fn matches_the_ornstein_uhlenbeck_closed_form() {
        let t = [0.5, 3.0, 40.0];
        let q = [1.0, 2.0, 0.1];
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![-1.0 / t[0], -1.0 / t[1], -1.0 / t[2]]));
        let w = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(q.to_vec()));
        for h in [1e-3, 0.01, 0.7, 25.0] {
            let d = discretise(&a, &w, h).unwrap();
            for i in 0..3 {
                let phi = (-h / t[i]).exp();
                let qd = q[i] * t[i] / 2.0 * (1.0 - (-2.0 * h / t[i]).exp());
                assert!((d.transition[(i, i)] - phi).abs() <= 1e-12 * phi, "h = {h}, i = {i}");
                assert!((d.noise_covariance[(i, i)] - qd).abs() <= 1e-12 * qd, "h = {h}, i = {i}");
            }
        }
        let p = stationary_covariance(&a, &w).unwrap();
        for i in 0..3 {
            assert!((p[(i, i)] - q[i] * t[i] / 2.0).abs() <= 1e-12 * q[i] * t[i]);
        }
    }

    /// The stationary covariance solves the Lyapunov equation A P + P Aᵀ + W = 0 for a coupled,
    /// non-normal A (residual at round-off, 1e-12 of ‖W‖).
    #[test]
    fn stationary_covariance_solves_the_lyapunov_equation() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.5, -19.5, -12.8]);
        let mut w = DMatrix::zeros(3, 3);
        w[(2, 2)] = std::f64::consts::PI;
        let p = stationary_covariance(&a, &w).unwrap();
        let residual = &a * &p + &p * a.transpose() + &w;
        assert!(residual.amax() < 1e-12 * w.amax(), "residual {residual}");
        let unstable = DMatrix::from_diagonal_element(3, 3, 0.1);
        assert!(stationary_covariance(&unstable, &w).is_err());
        assert!(discretise(&a, &w, -1.0).is_err());
    }

    #[test]
    fn psd_cholesky_factors_rank_deficient_matrices() {
        let full = DMatrix::from_row_slice(3, 3, &[4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0]);
        let l = psd_cholesky(&full);
        assert!((&l * l.transpose() - &full).amax() < 1e-14);
        let v = nalgebra::DVector::from_vec(vec![1.0, -2.0, 0.5]);
        let rank_one = &v * v.transpose();
        let l = psd_cholesky(&rank_one);
        assert!((&l * l.transpose() - &rank_one).amax() < 1e-14);
        assert_eq!(psd_cholesky(&DMatrix::zeros(3, 3)), DMatrix::zeros(3, 3));
    }
}
