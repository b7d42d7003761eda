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

/// One axis's exact discrete filter at one airspeed, scale length and intensity, as plain arrays
/// of [`FILTER_STATES`] (the filter's `order` first entries are used; the rest stay zero).
#[derive(Debug, Clone, Copy)]
struct AxisFilter {
    order: usize,
    transition: Square,
    noise_factor: Square,
    stationary_factor: Square,
    output: [f64; FILTER_STATES],
    variance_m2_s2: f64,
}

/// One axis: its filter, noise stream and state.
#[derive(Debug, Clone)]
struct AxisGenerator {
    enabled: bool,
    stream: u64,
    filter: AxisFilter,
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

impl AxisFilter {
    fn new(spec: &TurbulenceSpec, axis: TurbulenceAxis, dt_s: f64) -> Result<Self, DisturbanceError> {
        let r = realise(spec.model, axis, spec.sigma_m_s.get(axis), spec.scale_length_m.get(axis), spec.airspeed_m_s);
        let intensity = &r.b * r.b.transpose() * PI;
        let discrete = discretise(&r.a, &intensity, dt_s)?;
        let p = stationary_covariance(&r.a, &intensity)?;
        let mut output = [0.0; FILTER_STATES];
        output[..r.order].copy_from_slice(r.c.as_slice());
        Ok(AxisFilter {
            order: r.order,
            transition: rows(&discrete.transition),
            noise_factor: rows(&psd_cholesky(&discrete.noise_covariance)),
            stationary_factor: rows(&psd_cholesky(&p)),
            output,
            variance_m2_s2: (r.c.transpose() * &p * &r.c)[0],
        })
    }
}

impl AxisGenerator {
    fn new(spec: &TurbulenceSpec, axis: TurbulenceAxis, dt_s: f64) -> Result<Self, DisturbanceError> {
        let stream = axis.index() as u64;
        let mut generator = AxisGenerator {
            enabled: spec.axes.get(axis),
            stream,
            filter: AxisFilter::new(spec, axis, dt_s)?,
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
            let f = &self.filter;
            self.state = advanced(&mut self.normals, f.order, &self.state, &zero, &f.stationary_factor);
        }
    }

    fn step(&mut self) -> f64 {
        if !self.enabled {
            return 0.0;
        }
        let f = &self.filter;
        let (mut y, mut i) = (0.0, 0);
        while i < f.order {
            y += f.output[i] * self.state[i];
            i += 1;
        }
        self.state = advanced(&mut self.normals, f.order, &self.state, &f.transition, &f.noise_factor);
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

/// The discrete filters of a [`Turbulence`] at one flight condition, without state: what a change
/// of the flight condition swaps in ([`Turbulence::adopt`]).
#[derive(Debug, Clone, Copy)]
pub struct TurbulenceFilters {
    spec: TurbulenceSpec,
    axes: [AxisFilter; 3],
}

impl TurbulenceFilters {
    pub fn spec(&self) -> &TurbulenceSpec {
        &self.spec
    }
}

/// A running turbulence generator at a fixed time step.
#[derive(Debug, Clone)]
pub struct Turbulence {
    spec: TurbulenceSpec,
    dt_s: f64,
    axes: [AxisGenerator; 3],
    altitude_law: Option<AltitudeLaw>,
}

/// Turbulence whose intensities and scale lengths follow the altitude (MIL-F-8785C at a level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AltitudeLaw {
    pub level: TurbulenceLevel,
    /// Altitude above ground at the start condition, m: the flight condition's altitude changes
    /// move it by the same amount (the ground's elevation is constant).
    pub altitude_m: f64,
}

/// A generator's spec, step and altitude law: builds its filters at another flight condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurbulenceTuner {
    pub spec: TurbulenceSpec,
    pub dt_s: f64,
    pub altitude_law: Option<AltitudeLaw>,
}

impl TurbulenceTuner {
    /// The filters at `airspeed_m_s` (the frozen field crossed at the new speed: L/V changes) and
    /// `climb_m` above the start condition (with an [`AltitudeLaw`], σ and L at the new height
    /// above ground; otherwise the configured σ and L), for [`Turbulence::adopt`]. Allocates (the
    /// discretisation): build it off the real-time thread.
    pub fn filters_for(&self, airspeed_m_s: f64, climb_m: f64) -> Result<TurbulenceFilters, DisturbanceError> {
        let (sigma_m_s, scale_length_m) = match self.altitude_law {
            Some(law) => {
                let p = milspec_turbulence(self.spec.model, law.level, law.altitude_m + climb_m)?;
                (p.sigma_m_s, p.scale_length_m)
            }
            None => (self.spec.sigma_m_s, self.spec.scale_length_m),
        };
        let spec = TurbulenceSpec { airspeed_m_s, sigma_m_s, scale_length_m, ..self.spec };
        spec.validate()?;
        Ok(TurbulenceFilters {
            spec,
            axes: [
                AxisFilter::new(&spec, TurbulenceAxis::U, self.dt_s)?,
                AxisFilter::new(&spec, TurbulenceAxis::V, self.dt_s)?,
                AxisFilter::new(&spec, TurbulenceAxis::W, self.dt_s)?,
            ],
        })
    }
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
        Ok(Turbulence { spec, dt_s, axes, altitude_law: None })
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

    /// What building this generator's filters at another condition needs ([`TurbulenceTuner`]):
    /// plain data, to send to a model-builder thread.
    pub fn tuner(&self) -> TurbulenceTuner {
        TurbulenceTuner { spec: self.spec, dt_s: self.dt_s, altitude_law: self.altitude_law }
    }

    /// Intensities and scale lengths that follow the altitude: MIL-F-8785C at `level`, at
    /// `altitude_m` above ground at the start condition ([`TurbulenceTuner::filters_for`]).
    pub fn follow_altitude(&mut self, level: TurbulenceLevel, altitude_m: f64) {
        self.altitude_law = Some(AltitudeLaw { level, altitude_m });
    }

    /// Continues the same frozen field at the airspeed, intensities and scale lengths of `f`
    /// (built by [`TurbulenceTuner::filters_for`] of this generator's [`Turbulence::tuner`]): the filter coefficients are
    /// replaced and each axis's state x is rescaled by √(L_old V_new / (L_new V_old)). Every
    /// section state of a filter is white noise of intensity π passed through poles at p/T,
    /// T = L/V, so x·√(L/V) has a stationary distribution that depends on neither L nor V (it is
    /// the state of the same spatial filter in the distance L·Ω); with σ and L unchanged the
    /// output C x is then exactly continuous, and the noise streams go on (the run stays
    /// deterministic for its seed). A change of σ scales the output by σ_new/σ_old.
    /// Allocation-free.
    pub fn adopt(&mut self, f: &TurbulenceFilters) {
        for (k, axis) in TurbulenceAxis::ALL.into_iter().enumerate() {
            let scale = (self.spec.scale_length_m.get(axis) * f.spec.airspeed_m_s
                / (f.spec.scale_length_m.get(axis) * self.spec.airspeed_m_s))
                .sqrt();
            let g = &mut self.axes[k];
            for x in &mut g.state[..g.filter.order] {
                *x *= scale;
            }
            g.filter = f.axes[k];
        }
        self.spec = f.spec;
    }

    /// Stationary variance of each axis's output, m²/s² (σ² for Dryden, σ² times the variance
    /// ratio of [`super::shaping::spectrum_fit`] for von Kármán; that of a disabled axis too).
    pub fn stationary_variance_m2_s2(&self) -> PerAxis<f64> {
        let v = |k: usize| self.axes[k].filter.variance_m2_s2;
        PerAxis { u: v(0), v: v(1), w: v(2) }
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

    /// Retuned to the same condition the generator goes on bit for bit; to another airspeed
    /// and scale length, the output at the swap is continuous (the state rescaled) and the
    /// filters are those of a generator made there.
    #[test]
    fn adopted_filters_continue_the_same_field() {
        for model in [TurbulenceModel::Dryden, TurbulenceModel::VonKarman] {
            let mut a = Turbulence::new(spec(model), 0.01).unwrap();
            let mut b = a.clone();
            let _ = (bits(&mut a, 100), bits(&mut b, 100));
            let same = b.tuner().filters_for(50.0, 0.0).unwrap();
            b.adopt(&same);
            assert_eq!(bits(&mut a, 1000), bits(&mut b, 1000), "{model:?}: same condition");

            let scale = PerAxis { u: 400.0, v: 300.0, w: 90.0 };
            let mut tuner = a.tuner();
            tuner.spec.scale_length_m = scale;
            let other = tuner.filters_for(65.0, 0.0).unwrap();
            let before = a.clone().step();
            a.adopt(&other);
            let after = a.clone().step();
            for (x, y, sigma) in
                [(before.u_m_s, after.u_m_s, 2.0), (before.v_m_s, after.v_m_s, 1.5), (before.w_m_s, after.w_m_s, 1.0)]
            {
                // ~10 states, products and a square root: a few ulps of σ.
                assert!((x - y).abs() <= 64.0 * f64::EPSILON * sigma, "{model:?}: {x} -> {y}");
            }
            let fresh =
                Turbulence::new(TurbulenceSpec { airspeed_m_s: 65.0, scale_length_m: scale, ..spec(model) }, 0.01)
                    .unwrap();
            assert_eq!(a.spec(), fresh.spec());
            for k in 0..3 {
                assert_eq!(a.axes[k].filter.transition, fresh.axes[k].filter.transition, "{model:?} axis {k}");
                assert_eq!(a.axes[k].filter.output, fresh.axes[k].filter.output);
            }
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
            let n = w.filter.order;
            let ft_c: Vec<f64> =
                (0..n).map(|j| (0..n).map(|i| w.filter.noise_factor[i][j] * w.filter.output[i]).sum()).collect();
            let one_step_variance: f64 = ft_c.iter().map(|v| v * v).sum();
            if dt > 1.0 {
                assert!((one_step_variance / w.filter.variance_m2_s2 - 1.0).abs() < 1e-9, "{one_step_variance}");
            }
        }
        let zero = TurbulenceSpec { sigma_m_s: PerAxis::splat(0.0), ..spec(TurbulenceModel::Dryden) };
        let mut t = Turbulence::new(zero, 0.01).unwrap();
        assert_eq!(t.step(), GustVelocity::default());
    }
}
