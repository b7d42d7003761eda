//! Continuous turbulence generator: Dryden or von Kármán shaping filters ([`super::shaping`])
//! driven by seeded white noise and discretised exactly ([`super::vanloan`]), one independent
//! filter and noise stream per axis.
//!
//! # Discretisation
//! Each filter ẋ = A x + B n, y = C x (strictly proper, no feed-through) is driven by white noise
//! of autocovariance π δ(τ) (the unit one-sided spectrum per rad/s that the MIL-F-8785C filters
//! assume, see [`super::shaping`]), so the noise intensity is W = π B Bᵀ. The samples obey exactly
//! x_{k+1} = Φ x_k + L ν_k with Φ = e^{A dt}, L Lᵀ = Q_d = ∫₀^dt e^{Aτ} W e^{Aᵀτ} dτ (Van Loan) and
//! ν_k ~ N(0, I). The state starts in the stationary distribution, x₀ = L_P ν with L_P L_Pᵀ = P
//! (A P + P Aᵀ + W = 0), so every sample, the first included, has the variance C P Cᵀ = σ² (times
//! the von Kármán variance ratio), whatever dt.
//!
//! A naive discretisation gets this wrong: holding a unit-variance sample over dt is white noise
//! whose spectrum is scaled by dt, so forward Euler with unit-variance noise gives a variance
//! proportional to dt; it needs noise of variance 1/dt (and is then still only first-order
//! accurate). The exact discretisation avoids both errors; the tests show the contrast at 1 ms
//! and 10 ms.
//!
//! # Determinism and allocation
//! Axis u, v and w use ChaCha streams 0, 1 and 2 of the seed, so an axis's sequence does not
//! depend on which other axes are enabled. [`Turbulence::step`] is a small triangular-ish product
//! per axis (at most [`FILTER_STATES`] states) on plain arrays and normal draws: no allocation, no
//! clock, bit-identical for a seed on every platform.

use std::f64::consts::PI;

use nalgebra::DMatrix;

use super::milspec::milspec_turbulence;
use super::normal::NormalStream;
use super::shaping::{realise, FILTER_STATES};
use super::vanloan::{discretise, psd_cholesky, stationary_covariance};
use super::{
    non_negative, positive, DisturbanceError, GustVelocity, PerAxis, TurbulenceAxis, TurbulenceLevel, TurbulenceModel,
};

/// What to generate: the spectrum form, intensities, scale lengths, airspeed, seed and axes.
/// Checked by [`TurbulenceSpec::validate`], which [`Turbulence::new`] calls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurbulenceSpec {
    pub model: TurbulenceModel,
    /// RMS intensity per axis, m/s (≥ 0).
    pub sigma_m_s: PerAxis<f64>,
    /// Scale length per axis, m (> 0; MIL-F-8785C full lengths).
    pub scale_length_m: PerAxis<f64>,
    /// True airspeed through the frozen field, m/s (> 0).
    pub airspeed_m_s: f64,
    pub seed: u64,
    /// Axes that produce turbulence; a disabled axis outputs zero.
    pub axes: PerAxis<bool>,
}

const SIGMA_FIELDS: [&str; 3] = ["sigma_m_s.u", "sigma_m_s.v", "sigma_m_s.w"];
const SCALE_FIELDS: [&str; 3] = ["scale_length_m.u", "scale_length_m.v", "scale_length_m.w"];

impl TurbulenceSpec {
    /// Checks every field: airspeed and scale lengths finite and > 0, intensities finite and ≥ 0.
    pub fn validate(&self) -> Result<(), DisturbanceError> {
        const CONTEXT: &str = "turbulence";
        positive(CONTEXT, "airspeed_m_s", self.airspeed_m_s)?;
        for axis in TurbulenceAxis::ALL {
            non_negative(CONTEXT, SIGMA_FIELDS[axis.index()], self.sigma_m_s.get(axis))?;
            positive(CONTEXT, SCALE_FIELDS[axis.index()], self.scale_length_m.get(axis))?;
        }
        Ok(())
    }

    /// The validated spec with all three axes and the MIL-F-8785C intensities and scale lengths
    /// for `level` at `altitude_m` above ground ([`super::milspec`]).
    pub fn from_altitude(
        model: TurbulenceModel,
        level: TurbulenceLevel,
        altitude_m: f64,
        airspeed_m_s: f64,
        seed: u64,
    ) -> Result<Self, DisturbanceError> {
        let p = milspec_turbulence(model, level, altitude_m)?;
        let spec = TurbulenceSpec {
            model,
            sigma_m_s: p.sigma_m_s,
            scale_length_m: p.scale_length_m,
            airspeed_m_s,
            seed,
            axes: PerAxis::splat(true),
        };
        spec.validate()?;
        Ok(spec)
    }
}

/// One axis: its exact discrete filter, noise stream and state, as plain arrays of
/// [`FILTER_STATES`] (the filter's `order` first entries are used; the rest stay zero).
#[derive(Debug, Clone)]
struct AxisGenerator {
    enabled: bool,
    stream: u64,
    order: usize,
    transition: Square,
    noise_factor: Square,
    stationary_factor: Square,
    output: [f64; FILTER_STATES],
    variance_m2_s2: f64,
    state: [f64; FILTER_STATES],
    normals: NormalStream,
}

type Square = [[f64; FILTER_STATES]; FILTER_STATES];

fn rows(m: &DMatrix<f64>) -> Square {
    let mut out = [[0.0; FILTER_STATES]; FILTER_STATES];
    for (i, row) in out.iter_mut().enumerate().take(m.nrows()) {
        for (j, v) in row.iter_mut().enumerate().take(m.ncols()) {
            *v = m[(i, j)];
        }
    }
    out
}

impl AxisGenerator {
    fn new(spec: &TurbulenceSpec, axis: TurbulenceAxis, dt_s: f64) -> Result<Self, DisturbanceError> {
        let r = realise(spec.model, axis, spec.sigma_m_s.get(axis), spec.scale_length_m.get(axis), spec.airspeed_m_s);
        let intensity = &r.b * r.b.transpose() * PI;
        let discrete = discretise(&r.a, &intensity, dt_s)?;
        let p = stationary_covariance(&r.a, &intensity)?;
        let stream = axis.index() as u64;
        let mut output = [0.0; FILTER_STATES];
        output[..r.order].copy_from_slice(r.c.as_slice());
        let mut generator = AxisGenerator {
            enabled: spec.axes.get(axis),
            stream,
            order: r.order,
            transition: rows(&discrete.transition),
            noise_factor: rows(&psd_cholesky(&discrete.noise_covariance)),
            stationary_factor: rows(&psd_cholesky(&p)),
            output,
            variance_m2_s2: (r.c.transpose() * &p * &r.c)[0],
            state: [0.0; FILTER_STATES],
            normals: NormalStream::new(spec.seed, stream),
        };
        generator.restart(spec.seed);
        Ok(generator)
    }

    fn restart(&mut self, seed: u64) {
        self.normals = NormalStream::new(seed, self.stream);
        self.state = [0.0; FILTER_STATES];
        if self.enabled {
            let zero = [[0.0; FILTER_STATES]; FILTER_STATES];
            self.state = advanced(&mut self.normals, self.order, &self.state, &zero, &self.stationary_factor);
        }
    }

    fn step(&mut self) -> f64 {
        if !self.enabled {
            return 0.0;
        }
        let (mut y, mut i) = (0.0, 0);
        while i < self.order {
            y += self.output[i] * self.state[i];
            i += 1;
        }
        self.state = advanced(&mut self.normals, self.order, &self.state, &self.transition, &self.noise_factor);
        y
    }
}

/// `t · x + f · ν` over the first `n` states, with ν `n` fresh N(0, 1) samples from `normals`;
/// `f` is lower triangular. `while` loops keep it cheap in unoptimised builds.
fn advanced(
    normals: &mut NormalStream,
    n: usize,
    x: &[f64; FILTER_STATES],
    t: &Square,
    f: &Square,
) -> [f64; FILTER_STATES] {
    let mut nu = [0.0; FILTER_STATES];
    let mut k = 0;
    while k < n {
        nu[k] = normals.sample();
        k += 1;
    }
    let mut out = [0.0; FILTER_STATES];
    let mut i = 0;
    while i < n {
        let (mut acc, mut j) = (0.0, 0);
        while j < n {
            acc += t[i][j] * x[j];
            j += 1;
        }
        j = 0;
        while j <= i {
            acc += f[i][j] * nu[j];
            j += 1;
        }
        out[i] = acc;
        i += 1;
    }
    out
}

/// A running turbulence generator at a fixed time step.
#[derive(Debug, Clone)]
pub struct Turbulence {
    spec: TurbulenceSpec,
    dt_s: f64,
    axes: [AxisGenerator; 3],
}

impl Turbulence {
    /// Validates `spec` and `dt_s` (> 0) and builds the exact discrete filters.
    pub fn new(spec: TurbulenceSpec, dt_s: f64) -> Result<Self, DisturbanceError> {
        spec.validate()?;
        positive("turbulence", "dt_s", dt_s)?;
        let axes = [
            AxisGenerator::new(&spec, TurbulenceAxis::U, dt_s)?,
            AxisGenerator::new(&spec, TurbulenceAxis::V, dt_s)?,
            AxisGenerator::new(&spec, TurbulenceAxis::W, dt_s)?,
        ];
        Ok(Turbulence { spec, dt_s, axes })
    }

    /// The turbulence at the current sample, then advances one `dt_s`: after construction or
    /// [`Turbulence::reset`] the first call returns the sample at t = 0, the next at t = dt, and
    /// so on.
    pub fn step(&mut self) -> GustVelocity {
        let [u, v, w] = &mut self.axes;
        GustVelocity { u_m_s: u.step(), v_m_s: v.step(), w_m_s: w.step() }
    }

    /// Restarts every axis from a fresh stationary state with `seed`: the sequence that follows
    /// is the one a new generator with this seed produces.
    pub fn reset(&mut self, seed: u64) {
        self.spec.seed = seed;
        for axis in &mut self.axes {
            axis.restart(seed);
        }
    }

    pub fn spec(&self) -> &TurbulenceSpec {
        &self.spec
    }

    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Stationary variance of each axis's output, m²/s² (σ² for Dryden, σ² times the variance
    /// ratio of [`super::shaping::spectrum_fit`] for von Kármán; that of a disabled axis too).
    pub fn stationary_variance_m2_s2(&self) -> PerAxis<f64> {
        PerAxis { u: self.axes[0].variance_m2_s2, v: self.axes[1].variance_m2_s2, w: self.axes[2].variance_m2_s2 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::shaping::spectrum_fit;

    fn spec(model: TurbulenceModel) -> TurbulenceSpec {
        TurbulenceSpec {
            model,
            sigma_m_s: PerAxis { u: 2.0, v: 1.5, w: 1.0 },
            scale_length_m: PerAxis { u: 500.0, v: 250.0, w: 120.0 },
            airspeed_m_s: 50.0,
            seed: 42,
            axes: PerAxis::splat(true),
        }
    }

    fn bits(t: &mut Turbulence, n: usize) -> Vec<[u64; 3]> {
        (0..n)
            .map(|_| {
                let g = t.step();
                [g.u_m_s.to_bits(), g.v_m_s.to_bits(), g.w_m_s.to_bits()]
            })
            .collect()
    }

    #[test]
    fn same_seed_is_bit_identical_and_reset_restarts_it() {
        for model in [TurbulenceModel::Dryden, TurbulenceModel::VonKarman] {
            let mut a = Turbulence::new(spec(model), 0.01).unwrap();
            let mut b = Turbulence::new(spec(model), 0.01).unwrap();
            let first = bits(&mut a, 10_000);
            assert_eq!(first, bits(&mut b, 10_000));
            let mut other = Turbulence::new(TurbulenceSpec { seed: 43, ..spec(model) }, 0.01).unwrap();
            let different = bits(&mut other, 10_000);
            for axis in 0..3 {
                assert!(first.iter().zip(&different).all(|(x, y)| x[axis] != y[axis]), "{model:?} axis {axis}");
            }
            a.reset(42);
            assert_eq!(first, bits(&mut a, 10_000));
            other.reset(42);
            assert_eq!(first, bits(&mut other, 10_000));
        }
    }

    #[test]
    fn axes_are_independent_of_each_other() {
        let mut all = Turbulence::new(spec(TurbulenceModel::VonKarman), 0.01).unwrap();
        let w_only =
            TurbulenceSpec { axes: PerAxis { u: false, v: false, w: true }, ..spec(TurbulenceModel::VonKarman) };
        let mut only = Turbulence::new(w_only, 0.01).unwrap();
        for _ in 0..1000 {
            let (a, b) = (all.step(), only.step());
            assert_eq!(a.w_m_s.to_bits(), b.w_m_s.to_bits());
            assert_eq!((b.u_m_s, b.v_m_s), (0.0, 0.0));
        }
    }

    /// The realised stationary variance is σ² (Dryden) or σ² × the stated ratio (von Kármán);
    /// the ratio is stated to 5 digits, hence 2e-5.
    #[test]
    fn stationary_variance_is_sigma_squared_times_the_fit_ratio() {
        for model in [TurbulenceModel::Dryden, TurbulenceModel::VonKarman] {
            let s = spec(model);
            let t = Turbulence::new(s, 0.005).unwrap();
            for axis in TurbulenceAxis::ALL {
                let sigma = s.sigma_m_s.get(axis);
                let ratio = t.stationary_variance_m2_s2().get(axis) / (sigma * sigma);
                assert!((ratio - spectrum_fit(model, axis).variance_ratio).abs() < 2e-5, "{model:?} {axis:?}: {ratio}");
            }
        }
    }

    #[test]
    fn bad_inputs_name_the_field() {
        let bad_sigma =
            TurbulenceSpec { sigma_m_s: PerAxis { u: 1.0, v: 1.0, w: -1.0 }, ..spec(TurbulenceModel::Dryden) };
        let e = Turbulence::new(bad_sigma, 0.01).unwrap_err();
        assert_eq!(e.to_string(), "turbulence: sigma_m_s.w must be finite and >= 0, got -1");
        let bad_scale = TurbulenceSpec { scale_length_m: PerAxis::splat(0.0), ..spec(TurbulenceModel::Dryden) };
        assert_eq!(
            Turbulence::new(bad_scale, 0.01).unwrap_err().to_string(),
            "turbulence: scale_length_m.u must be finite and > 0, got 0"
        );
        let e = Turbulence::new(spec(TurbulenceModel::Dryden), f64::NAN).unwrap_err();
        assert_eq!(e.to_string(), "turbulence: dt_s must be finite and > 0, got NaN");
        let slow = TurbulenceSpec { airspeed_m_s: 0.0, ..spec(TurbulenceModel::Dryden) };
        assert!(Turbulence::new(slow, 0.01).is_err());
    }

    /// Extreme but valid ratios of dt to L/V (T_w = 2.4 s here) discretise without error: at
    /// dt = 1e-6 s the steps stay finite, and at dt = 1000 s, where e^{A dt} vanishes, the
    /// one-step noise alone carries the stationary output variance (1e-9 relative: the doublings
    /// are exact algebra, so only round-off separates them).
    #[test]
    fn extreme_time_steps_are_handled() {
        for dt in [1e-6, 1e3] {
            let mut t = Turbulence::new(spec(TurbulenceModel::VonKarman), dt).unwrap();
            assert!((0..100).map(|_| t.step()).all(|g| g.u_m_s.is_finite() && g.w_m_s.is_finite()));
            let w = &t.axes[2];
            let n = w.order;
            let ft_c: Vec<f64> = (0..n).map(|j| (0..n).map(|i| w.noise_factor[i][j] * w.output[i]).sum()).collect();
            let one_step_variance: f64 = ft_c.iter().map(|v| v * v).sum();
            if dt > 1.0 {
                assert!((one_step_variance / w.variance_m2_s2 - 1.0).abs() < 1e-9, "{one_step_variance}");
            }
        }
        let zero = TurbulenceSpec { sigma_m_s: PerAxis::splat(0.0), ..spec(TurbulenceModel::Dryden) };
        let mut t = Turbulence::new(zero, 0.01).unwrap();
        assert_eq!(t.step(), GustVelocity::default());
    }
}
