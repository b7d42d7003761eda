//! Actuators + aeroelastic model → one continuous system with input δ_cmd → exact ZOH
//! discretisation → [`DiscretePlant`], the allocation-free stepper.
//!
//! Owns: the combination algebra, the balanced block-exponential ZOH, the discrete spectral
//! radius check, and the per-step arithmetic (x⁺ = Φ x + Γ u, actuator saturation, divergence
//! guard, y = C x⁺ + D u). It must not read a clock, sleep, log or allocate inside
//! [`DiscretePlant::step`]; time belongs to [`crate::runtime`].
//!
//! # Combined system
//!
//! State x = [x_act (actuators, in surface order), x_m (model)], input u = δ_cmd − δ_trim
//! (perturbation of the commanded deflection; the commands themselves are absolute, see
//! [`crate::plant::actuator`]). With the actuator outputs
//! δ = C_δ x_act, δ̇ = C_δ̇ x_act, δ̈ = C_δ̈ x_act + D_δ̈ u (D_δ̈ ≠ 0 only for second-order
//! actuators) and the model's B = [B_δ B_δ̇ B_δ̈], D = [D_δ D_δ̇ D_δ̈]:
//!
//! ```text
//! A = [ A_act                                0   ]     B = [ B_act        ]
//!     [ B_δ C_δ + B_δ̇ C_δ̇ + B_δ̈ C_δ̈         A_m ]         [ B_δ̈ D_δ̈      ]
//! C = [ D_δ C_δ + D_δ̇ C_δ̇ + D_δ̈ C_δ̈         C_m ]     D = [ D_δ̈ D_δ̈      ]
//!     [ C_δ                                  0   ]         [ 0            ]
//! ```
//!
//! The last n_c outputs are the actual surface deflections, named `delta_<surface>` (unit rad),
//! reported in absolute deflection (trim added back).
//!
//! # Discretisation
//!
//! Zero-order hold on u: [Φ Γ; 0 I] = expm([[A B]; [0 0]]·dt), with the block matrix balanced
//! (Parlett–Reinsch) before nalgebra's Al-Mohy–Higham `exp()` and unbalanced after
//! (without balancing, a block matrix mixing fast structural and slow rigid-body rates loses
//! digits in the scaling and squaring). Computed once, at construction, for the
//! configured dt. The eigenvalues of Φ (balanced, faer) give the spectral radius (reported).
//! Open-loop instability follows one policy (`stability`): slow unstable roots run and are named
//! with their time to double; an unstable elastic root or a root doubling faster than 0.5 s is
//! refused unless `allow_unstable` is set.
//!
//! # Step timing convention
//!
//! `step(u_k)` holds u_k over [t_k, t_k+1), advances x_k → x_k+1, saturates the actuator states,
//! and returns y_k+1 = C x_k+1 + D u_k: the outputs at the end of the step, with the feedthrough
//! evaluated with the still-held command (the left limit at t_k+1). This is the lockstep
//! convention "command k in, state k+1 out".

use nalgebra::linalg::balancing::{balance_parlett_reinsch, unbalance};
use nalgebra::{Complex, DMatrix};

use super::actuator::{ActuatorClamp, ActuatorSpec};
use super::kernels::{GemvKernel, KernelKind};
use crate::model::THROTTLE_CHANNEL;
use crate::statespace::{ContinuousModel, Signal, Trim};

/// Tolerance on the discrete spectral radius: ρ(Φ) ≤ 1 + this is accepted as stable (a
/// continuous λ = 0, e.g. a heading or altitude integrator, maps to exactly 1 in exact
/// arithmetic).
pub const SPECTRAL_RADIUS_TOL: f64 = 1e-9;

/// Errors building a plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error("model: {0}")]
    Model(String),
    #[error("actuators: expected {expected} actuator specs (one per surface), got {got}")]
    ActuatorCount { expected: usize, got: usize },
    #[error("actuator for surface '{surface}': {reason}")]
    Actuator { surface: String, reason: String },
    #[error("dt: must be finite and > 0 s, got {0}")]
    Dt(f64),
    #[error("max_state_norm: must be > 0, got {0}")]
    NormBound(f64),
    #[error(
        "unstable model: {modes} (an unstable elastic root is flutter or structural divergence at \
         the model's flight condition; a root doubling in less than {min_s} s is refused); to run it \
         anyway: --allow-unstable, or allow_unstable = true in the plant config"
    )]
    Unstable { modes: String, min_s: f64 },
    #[error("eigenvalues of the transition matrix: {0}")]
    Eigen(String),
}

/// The continuous actuator + model system (input δ_cmd − δ_trim).
#[derive(Debug, Clone, PartialEq)]
pub struct CombinedSystem {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    /// State names: `act:<surface>:delta|rate|accel`, the model's states, `gust:<axis>`.
    pub state_names: Vec<String>,
    /// The model's core outputs, `delta_<surface>` (rad), the model's sensor outputs, the gust
    /// angles (`w_gust`, `v_gust`, rad).
    pub outputs: Vec<Signal>,
    pub surfaces: Vec<String>,
    /// Gust axes: inputs after the surface commands (their angle's rate, rad/s).
    pub gusts: Vec<String>,
    /// Trim true airspeed of the model, m/s (gust angles are gust velocities over it).
    pub airspeed_m_s: f64,
    /// The model's trim: its stability axes, in which the unstable roots are named.
    pub trim: Trim,
    pub actuators: Vec<ActuatorSpec>,
    /// The engine's throttle channel (index into `surfaces`), when the model has one.
    pub throttle: Option<usize>,
    /// Index of each actuator's δ state; δ̇ (and δ̈) follow.
    pub actuator_offsets: Vec<usize>,
    /// Number of actuator states (they come first).
    pub n_actuator_states: usize,
    /// Row of the first `delta_<surface>` output (= number of the model's core outputs).
    pub delta_output_offset: usize,
    /// The three [`aeroplant_proto::outputs::TOTALS`], when the model has the stability-axis
    /// outputs.
    pub total_rows: Option<TotalRows>,
}

/// Where the totals are and what they add up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TotalRows {
    /// Row of `total_V_m_s` (then `total_alpha_rad`, `total_theta_rad`).
    pub first_row: usize,
    /// Rows of u, w, θ.
    pub sources: [usize; 3],
    /// V, α0, θ0 of the condition now.
    pub trim: [f64; 3],
}

impl CombinedSystem {
    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }
    pub fn n_inputs(&self) -> usize {
        self.b.ncols()
    }
    pub fn n_outputs(&self) -> usize {
        self.c.nrows()
    }
}

fn check_finite(m: &DMatrix<f64>, what: &str) -> Result<(), PlantError> {
    if let Some(k) = m.iter().position(|v| !v.is_finite()) {
        let (i, j) = (k % m.nrows().max(1), k / m.nrows().max(1));
        return Err(PlantError::Model(format!("{what}[{i},{j}] is not finite ({})", m[(i, j)])));
    }
    Ok(())
}

fn check_shape(m: &DMatrix<f64>, what: &str, r: usize, c: usize) -> Result<(), PlantError> {
    if m.nrows() != r || m.ncols() != c {
        return Err(PlantError::Model(format!("{what} is {}x{}, expected {r}x{c}", m.nrows(), m.ncols())));
    }
    check_finite(m, what)
}

/// Combines one actuator per surface (in `model.surfaces` order) with the model, and one gust
/// integrator per gust axis of the model (see the module doc).
pub fn combine(model: &ContinuousModel, actuators: &[ActuatorSpec]) -> Result<CombinedSystem, PlantError> {
    let nc = model.n_surfaces();
    let ng = model.gusts.len();
    let nch = nc + ng;
    let nm = model.a.nrows();
    let ny = model.c.nrows();
    check_shape(&model.a, "A", nm, nm)?;
    check_shape(&model.b, "B", nm, 3 * nch)?;
    check_shape(&model.c, "C", ny, nm)?;
    check_shape(&model.d, "D", ny, 3 * nch)?;
    if model.states.len() != nm {
        return Err(PlantError::Model(format!("{} state names for {nm} states", model.states.len())));
    }
    if model.outputs.len() != ny {
        return Err(PlantError::Model(format!("{} output names for {ny} outputs", model.outputs.len())));
    }
    if model.n_sensor_outputs > ny {
        return Err(PlantError::Model(format!("{} sensor outputs of {ny} outputs", model.n_sensor_outputs)));
    }
    if actuators.len() != nc {
        return Err(PlantError::ActuatorCount { expected: nc, got: actuators.len() });
    }
    for (i, (s, spec)) in model.surfaces.iter().zip(actuators).enumerate() {
        spec.validate().map_err(|reason| PlantError::Actuator { surface: s.clone(), reason })?;
        if spec.dynamics.order() == 1 {
            // δ̈ of a first-order lag misses the command's own rate: only for a channel whose δ̇
            // and δ̈ reach nothing (the throttle).
            let rate_terms = [1, 2].iter().any(|&q| {
                let col = q * nch + i;
                model.b.column(col).iter().chain(model.d.column(col).iter()).any(|&x| x != 0.0)
            });
            if rate_terms {
                return Err(PlantError::Actuator {
                    surface: s.clone(),
                    reason: "a first-order actuator (an engine lag) needs a channel without rate or acceleration terms in the model (the throttle); this one has them".into(),
                });
            }
        }
        let name = aeroplant_proto::outputs::surface_deflection(s);
        if model.outputs.iter().any(|o| o.name == name) {
            return Err(PlantError::Model(format!("model already has an output named '{name}'")));
        }
    }
    for g in &model.gusts {
        if model.outputs.iter().any(|o| o.name == *g) {
            return Err(PlantError::Model(format!("model already has an output named '{g}'")));
        }
    }

    let mut offsets = Vec::with_capacity(nc);
    let mut na = 0;
    for spec in actuators {
        offsets.push(na);
        na += spec.dynamics.order();
    }
    // States [x_act (na), x_m (nm), g (ng)]; inputs [δ_cmd − δ_trim (nc), ġ (ng)].
    let n = na + nm + ng;
    let g_off = na + nm;
    let nu = nc + ng;

    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DMatrix::<f64>::zeros(n, nu);
    // Channel output maps: rows v_i, v̇_i, v̈_i (surfaces, then gust axes) over the full state
    // (actuator and gust columns only), and the feedthrough from the inputs.
    let zc = || DMatrix::<f64>::zeros(nch, n);
    let zd = || DMatrix::<f64>::zeros(nch, nu);
    let mut cd = [zc(), zc(), zc()];
    let mut dd = [zd(), zd(), zd()];
    let mut state_names = Vec::with_capacity(n);
    for (i, spec) in actuators.iter().enumerate() {
        let ss = spec.dynamics.state_space();
        let (o, k) = (offsets[i], ss.order);
        for r in 0..k {
            for c in 0..k {
                a[(o + r, o + c)] = ss.a[r][c];
            }
            b[(o + r, i)] = ss.b[r];
        }
        for (q, (cq, dq)) in cd.iter_mut().zip(dd.iter_mut()).enumerate() {
            for r in 0..k {
                cq[(i, o + r)] = ss.c[q][r];
            }
            dq[(i, i)] = ss.d[q];
        }
        for suffix in ["delta", "rate", "accel"].iter().take(k) {
            state_names.push(format!("act:{}:{suffix}", model.surfaces[i]));
        }
    }
    state_names.extend(model.states.iter().map(|s| s.name.clone()));
    // Gust integrators: ġ is the input, g the state; the gust's acceleration is 0.
    for k in 0..ng {
        b[(g_off + k, nc + k)] = 1.0;
        cd[0][(nc + k, g_off + k)] = 1.0;
        dd[1][(nc + k, nc + k)] = 1.0;
        state_names.push(format!("gust:{}", model.gusts[k]));
    }

    let mut a_mch = DMatrix::<f64>::zeros(nm, n);
    let mut b_m = DMatrix::<f64>::zeros(nm, nu);
    let mut c_mch = DMatrix::<f64>::zeros(ny, n);
    let mut d_m = DMatrix::<f64>::zeros(ny, nu);
    for q in 0..3 {
        let bq = model.b.columns(q * nch, nch);
        let dq = model.d.columns(q * nch, nch);
        a_mch += bq * &cd[q];
        b_m += bq * &dd[q];
        c_mch += dq * &cd[q];
        d_m += dq * &dd[q];
    }
    a.view_mut((na, 0), (nm, n)).copy_from(&a_mch);
    a.view_mut((na, na), (nm, nm)).copy_from(&model.a);
    b.view_mut((na, 0), (nm, nu)).copy_from(&b_m);

    // Outputs: the model's core outputs, the actual deflections, the model's sensor outputs,
    // the gust angles.
    let n_core = ny - model.n_sensor_outputs;
    let nso = model.n_sensor_outputs;
    let rows = ny + nc + ng;
    let mut c = DMatrix::<f64>::zeros(rows, n);
    let mut d = DMatrix::<f64>::zeros(rows, nu);
    let model_row = |r: usize| if r < n_core { r } else { r + nc };
    for r in 0..ny {
        let out = model_row(r);
        for j in 0..n {
            c[(out, j)] = c_mch[(r, j)];
        }
        for j in 0..nm {
            c[(out, na + j)] += model.c[(r, j)];
        }
        for j in 0..nu {
            d[(out, j)] = d_m[(r, j)];
        }
    }
    c.view_mut((n_core, 0), (nc, n)).copy_from(&cd[0].rows(0, nc));
    d.view_mut((n_core, 0), (nc, nu)).copy_from(&dd[0].rows(0, nc));
    c.view_mut((ny + nc, 0), (ng, n)).copy_from(&cd[0].rows(nc, ng));

    let mut outputs: Vec<Signal> = model.outputs[..n_core].to_vec();
    let throttle = model.thrust.as_ref().and_then(|_| model.surfaces.iter().position(|s| s == THROTTLE_CHANNEL));
    outputs.extend(model.surfaces.iter().enumerate().map(|(i, s)| {
        let unit = if Some(i) == throttle { "1" } else { "rad" };
        Signal::new(aeroplant_proto::outputs::surface_deflection(s), unit)
    }));
    outputs.extend(model.outputs[n_core..n_core + nso].iter().cloned());
    outputs.extend(model.gusts.iter().map(|g| Signal::labelled(g.clone(), "rad", "gust angle")));

    // Totals (trim + perturbation) of V, α, θ when the model has the stability-axis outputs:
    // V + u, α0 + w/V, θ0 + θ, evaluated after the output map from the u, w, θ outputs and the
    // trim of the condition now (zero rows of C and D).
    let row_of = |name: &str| outputs.iter().position(|o| o.name == name);
    let (mut c, mut d) = (c, d);
    let mut total_rows = None;
    if let (Some(iu), Some(iw), Some(it)) = (row_of("u"), row_of("w"), row_of("theta")) {
        let r0 = c.nrows();
        let mut c2 = DMatrix::<f64>::zeros(r0 + 3, n);
        let mut d2 = DMatrix::<f64>::zeros(r0 + 3, nu);
        c2.view_mut((0, 0), (r0, n)).copy_from(&c);
        d2.view_mut((0, 0), (r0, nu)).copy_from(&d);
        for (name, unit, meaning) in aeroplant_proto::outputs::TOTALS {
            outputs.push(Signal::labelled(name, unit, meaning));
        }
        total_rows = Some(TotalRows {
            first_row: r0,
            sources: [iu, iw, it],
            trim: [model.trim.v_m_s, model.trim.alpha0_rad, model.trim.theta0_rad],
        });
        c = c2;
        d = d2;
    }
    Ok(CombinedSystem {
        throttle,
        a,
        b,
        c,
        d,
        state_names,
        outputs,
        surfaces: model.surfaces.clone(),
        gusts: model.gusts.clone(),
        airspeed_m_s: model.trim.v_m_s,
        trim: model.trim.clone(),
        actuators: actuators.to_vec(),
        actuator_offsets: offsets,
        n_actuator_states: na,
        delta_output_offset: n_core,
        total_rows,
    })
}

/// Parlett–Reinsch balancing (nalgebra's, 2-norm), m ← D⁻¹ m D, returning D. nalgebra squares
/// row/column norms, which overflows (and then never terminates) for entries beyond ~1e154; such
/// matrices are first scaled by an exact power of two (balancing is scale invariant).
pub fn balance(m: &mut DMatrix<f64>) -> nalgebra::DVector<f64> {
    let amax = m.amax();
    if !amax.is_finite() || amax == 0.0 {
        return nalgebra::DVector::from_element(m.nrows(), 1.0);
    }
    if amax > 1e100 {
        let e = amax.log2().ceil() as i32;
        let s = 2f64.powi(-e);
        *m *= s;
        let d = balance_parlett_reinsch(m);
        *m /= s;
        d
    } else {
        balance_parlett_reinsch(m)
    }
}

/// Exact zero-order-hold discretisation, (Φ, Γ) from expm([[A B]; [0 0]]·dt), balanced.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut blk = DMatrix::<f64>::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    blk.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let d = balance(&mut blk);
    let mut e = blk.exp();
    unbalance(&mut e, &d);
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned())
}

/// Eigenvalues of a square matrix: Parlett–Reinsch balancing, then faer's QR algorithm.
pub fn eigenvalues_balanced(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, PlantError> {
    if m.nrows() == 0 {
        return Ok(Vec::new());
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(PlantError::Eigen("matrix has non-finite entries".into()));
    }
    let mut bm = m.clone();
    let _ = balance(&mut bm);
    let f = faer::Mat::<f64>::from_fn(bm.nrows(), bm.ncols(), |i, j| bm[(i, j)]);
    let ev = f.eigenvalues().map_err(|e| PlantError::Eigen(format!("{e:?}")))?;
    Ok(ev.into_iter().map(|z| Complex::new(z.re, z.im)).collect())
}

/// max |λ|.
pub fn spectral_radius(eigs: &[Complex<f64>]) -> f64 {
    eigs.iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// Construction options of a [`DiscretePlant`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOptions {
    /// Step, s (1 / rate_hz).
    pub dt_s: f64,
    /// Build even if ρ(Φ) > 1 + 1e-9.
    pub allow_unstable: bool,
    /// Divergence guard: ‖x‖₂ above this (or any non-finite state) stops the plant.
    pub max_state_norm: f64,
}

impl PlantOptions {
    /// Step `dt_s` with the defaults of [`crate::defaults`] (the same as a `plant.toml` that
    /// states only its rate).
    pub fn new(dt_s: f64) -> Self {
        Self { dt_s, allow_unstable: crate::defaults::ALLOW_UNSTABLE, max_state_norm: crate::defaults::MAX_STATE_NORM }
    }
}

/// Result of one [`DiscretePlant::step`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepOutcome {
    /// Advanced one step.
    Ok,
    /// Advanced one step and at least one actuator limit was active.
    Saturated,
    /// Not advanced: the state diverged (now or earlier). The state is frozen at its last good
    /// value and y holds the last finite outputs. Cleared only by [`DiscretePlant::reset_to_trim`].
    Diverged,
    /// Not advanced: the command has the wrong length or non-finite entries.
    InvalidInput,
}

/// Why an initial-condition request was refused. Carries no strings (no allocation on the
/// real-time control path); the caller names the output in its reply.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IcError {
    /// No output of that name.
    UnknownOutput,
    /// The output's row of C is zero: it does not depend on the state.
    NotStateDependent,
    /// Value not finite.
    NonFinite,
    /// A `delta_<surface>` value outside the surface's position limits.
    OutOfLimits { min: f64, max: f64 },
    /// The resulting state would exceed the divergence bound.
    ExceedsStateNorm,
    /// The plant has diverged; reset it first.
    Diverged,
}

impl std::fmt::Display for IcError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IcError::UnknownOutput => write!(f, "unknown output name"),
            IcError::NotStateDependent => write!(f, "output does not depend on the state"),
            IcError::NonFinite => write!(f, "value is not finite"),
            IcError::OutOfLimits { min, max } => {
                write!(f, "value outside the position limits [{min}, {max}]")
            }
            IcError::ExceedsStateNorm => write!(f, "state would exceed max_state_norm"),
            IcError::Diverged => write!(f, "plant has diverged; reset to trim first"),
        }
    }
}

impl std::error::Error for IcError {}

/// Whether the stepped state `x` leaves the divergence bound (‖x‖² > `max_norm_sq`) or is not
/// finite. ‖x‖² is taken in eight interleaved partial sums (a fixed order, so the batch and the
/// single plant decide alike; one chain would make the step wait on n add latencies); a
/// non-finite entry makes the sum non-finite. Allocation-free.
#[inline]
pub(crate) fn state_diverged(x: &[f64], max_norm_sq: f64) -> bool {
    let mut part = [0.0f64; 8];
    let mut chunks = x.chunks_exact(8);
    for c in &mut chunks {
        for (p, &v) in part.iter_mut().zip(c) {
            *p += v * v;
        }
    }
    for (p, &v) in part.iter_mut().zip(chunks.remainder()) {
        *p += v * v;
    }
    diverged_by_parts(&part, max_norm_sq, || x.iter().all(|v| v.is_finite()))
}

/// The decision of [`state_diverged`] from its eight partial sums (partial p: x_i² for the
/// i ≡ p mod 8, added in order of i); `all_finite` is asked only when ‖x‖² is not finite.
#[inline]
pub(crate) fn diverged_by_parts(part: &[f64; 8], max_norm_sq: f64, all_finite: impl FnOnce() -> bool) -> bool {
    let norm_sq = ((part[0] + part[1]) + (part[2] + part[3])) + ((part[4] + part[5]) + (part[6] + part[7]));
    let finite = norm_sq.is_finite() || all_finite();
    !finite || norm_sq.is_nan() || norm_sq > max_norm_sq
}

/// out = A z for a column-major `A`, the baseline kernel (see [`super::kernels`]: fixed
/// summation order, bit-reproducible, what every CPU runs).
pub use super::kernels::gemv_baseline as gemv_colmajor;

fn to_colmajor_block(left: &DMatrix<f64>, right: &DMatrix<f64>) -> Vec<f64> {
    // nalgebra storage is column-major already; [left | right] is left's storage then right's.
    let mut v = Vec::with_capacity(left.len() + right.len());
    v.extend_from_slice(left.as_slice());
    v.extend_from_slice(right.as_slice());
    v
}

/// Static description of a built plant (for a `meta` query / logs), serialisable to JSON.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PlantInfo {
    pub n_states: usize,
    pub n_actuator_states: usize,
    pub n_inputs: usize,
    pub n_outputs: usize,
    pub dt_s: f64,
    pub spectral_radius: f64,
    /// Eigenvalues of Φ with |λ| > 1 + 1e-9.
    pub n_unstable_eigenvalues: usize,
    /// The unstable roots of the continuous system, named, with their time to double.
    pub unstable_modes: Vec<super::stability::UnstableMode>,
    pub allow_unstable: bool,
    pub max_state_norm: f64,
    pub surfaces: Vec<String>,
    pub outputs: Vec<Signal>,
    pub state_names: Vec<String>,
    pub actuators: Vec<ActuatorInfo>,
}

/// One actuator in [`PlantInfo`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ActuatorInfo {
    pub surface: String,
    pub order: usize,
    /// [a0, a1, a2] (order 3) or [ωn, ζ] (order 2).
    pub coefficients: Vec<f64>,
    pub min_rad: f64,
    pub max_rad: f64,
    pub rate_rad_s: f64,
    pub trim_rad: f64,
}

#[derive(Debug, Clone)]
pub(crate) struct OutputMap {
    pub(crate) sel: Vec<(usize, usize)>,
    pub(crate) dense_rows: Vec<usize>,
    pub(crate) hd: Vec<f64>,
    yd: Vec<f64>,
    /// Rows of the `delta_<surface>` outputs and the trim added to each.
    pub(crate) offsets: Vec<(usize, f64)>,
    pub(crate) totals: Option<TotalRows>,
}

impl OutputMap {
    fn new(h: &[f64], ny: usize, nz: usize, delta_offset: usize, trim: &[f64], totals: Option<TotalRows>) -> Self {
        let mut sel = Vec::new();
        let mut dense_rows = Vec::new();
        let computed = totals.map_or(ny, |t| t.first_row);
        for i in 0..computed {
            let nz_cols: Vec<usize> = (0..nz).filter(|&j| h[j * ny + i] != 0.0).collect();
            if nz_cols.len() == 1 && h[nz_cols[0] * ny + i] == 1.0 {
                sel.push((i, nz_cols[0]));
            } else {
                dense_rows.push(i);
            }
        }
        let nd = dense_rows.len();
        let mut hd = vec![0.0; nd * nz];
        for j in 0..nz {
            for (k, &i) in dense_rows.iter().enumerate() {
                hd[j * nd + k] = h[j * ny + i];
            }
        }
        let offsets: Vec<(usize, f64)> = trim.iter().enumerate().map(|(s, &t)| (delta_offset + s, t)).collect();
        Self { sel, dense_rows, hd, yd: vec![0.0; nd], offsets, totals }
    }

    /// y = [C | D] z (+ trim on the delta rows). Allocation-free.
    #[inline]
    fn eval(&mut self, kernel: &GemvKernel, z: &[f64], y: &mut [f64]) {
        kernel.gemv(&mut self.yd, &self.hd, z);
        let yd = &self.yd;
        self.finish(|k| yd[k], |c| z[c], y);
    }

    /// The outputs from the dense rows' product (`yd(k)`: dense row k) and [x; u] (`z(c)`:
    /// entry c): copies, trim, totals. The accessors let a batch read one run out of its
    /// runs-inner blocks.
    #[inline]
    pub(crate) fn finish(&self, yd: impl Fn(usize) -> f64, z: impl Fn(usize) -> f64, y: &mut [f64]) {
        for (k, &r) in self.dense_rows.iter().enumerate() {
            y[r] = yd(k);
        }
        for &(r, c) in &self.sel {
            y[r] = z(c);
        }
        for &(r, t) in &self.offsets {
            y[r] += t;
        }
        if let Some(t) = &self.totals {
            let [iu, iw, it] = t.sources;
            let [v, a0, t0] = t.trim;
            y[t.first_row] = v + y[iu];
            y[t.first_row + 1] = a0 + y[iw] / v;
            y[t.first_row + 2] = t0 + y[it];
        }
    }
}

/// The discretised plant: preallocated buffers, allocation-free [`step`](Self::step).
#[derive(Debug, Clone)]
pub struct DiscretePlant {
    sys: CombinedSystem,
    phi: DMatrix<f64>,
    gamma: DMatrix<f64>,
    eigs: Vec<Complex<f64>>,
    radius: f64,
    /// Unstable roots of the continuous system, named (see `stability`).
    unstable: Vec<super::stability::UnstableMode>,
    opts: PlantOptions,
    n: usize,
    m: usize,
    /// [Φ | Γ], column-major, n × (n+m).
    g: Vec<f64>,
    /// [C | D], column-major, ny × (n+m) (initial conditions use the full map).
    h: Vec<f64>,
    /// Output map split for speed: rows of [C | D] that are a single 1.0 are copies of one
    /// entry of [x; u] (`sel`: (row, column)); the other rows form `hd` (column-major,
    /// dense_rows.len() × (n+m)), evaluated into `yd` and scattered.
    out_map: OutputMap,
    /// Current [x; u_pert] (u = last applied command, perturbation).
    z: Vec<f64>,
    /// Scratch for [x⁺; u].
    zn: Vec<f64>,
    /// Last finite outputs (delta rows absolute).
    y: Vec<f64>,
    /// Scratch outputs.
    yn: Vec<f64>,
    trim: Vec<f64>,
    clamps: Vec<ActuatorClamp>,
    max_norm_sq: f64,
    diverged: bool,
    steps: u64,
    /// The mat-vec kernel of both products, chosen once at build (see [`super::kernels`]).
    kernel: GemvKernel,
}

impl DiscretePlant {
    /// Combines, discretises and checks stability. `actuators` has one spec per model surface.
    pub fn new(model: &ContinuousModel, actuators: &[ActuatorSpec], opts: PlantOptions) -> Result<Self, PlantError> {
        let sys = combine(model, actuators)?;
        Self::from_combined(sys, opts)
    }

    /// Discretises an already combined system.
    pub fn from_combined(sys: CombinedSystem, opts: PlantOptions) -> Result<Self, PlantError> {
        if !opts.dt_s.is_finite() || opts.dt_s <= 0.0 {
            return Err(PlantError::Dt(opts.dt_s));
        }
        if opts.max_state_norm.is_nan() || opts.max_state_norm <= 0.0 {
            return Err(PlantError::NormBound(opts.max_state_norm));
        }
        let (phi, gamma) = zoh(&sys.a, &sys.b, opts.dt_s);
        check_finite(&phi, "Φ").map_err(|e| PlantError::Eigen(e.to_string()))?;
        let eigs = eigenvalues_balanced(&phi)?;
        let radius = spectral_radius(&eigs);
        // One policy for every user of the plant (see `stability`): slow instabilities run and
        // are named; flutter and fast divergence are refused unless allowed.
        let unstable = super::stability::unstable_modes(&sys.a, &sys.state_names, &sys.trim);
        let broken: Vec<String> = unstable.iter().filter(|m| m.is_broken()).map(|m| m.describe()).collect();
        if !broken.is_empty() && !opts.allow_unstable {
            return Err(PlantError::Unstable {
                modes: broken.join(", "),
                min_s: super::stability::MIN_TIME_TO_DOUBLE_S,
            });
        }
        let (n, m, ny) = (sys.n_states(), sys.n_inputs(), sys.n_outputs());
        let g = to_colmajor_block(&phi, &gamma);
        let h = to_colmajor_block(&sys.c, &sys.d);
        let trim: Vec<f64> = sys.actuators.iter().map(|a| a.trim).collect();
        let clamps = sys.actuators.iter().zip(&sys.actuator_offsets).map(|(a, &o)| ActuatorClamp::new(o, a)).collect();
        let out_map = OutputMap::new(&h, ny, n + m, sys.delta_output_offset, &trim, sys.total_rows);
        let mut p = Self {
            out_map,
            phi,
            gamma,
            eigs,
            radius,
            unstable,
            opts,
            n,
            m,
            g,
            h,
            z: vec![0.0; n + m],
            zn: vec![0.0; n + m],
            y: vec![0.0; ny],
            yn: vec![0.0; ny],
            trim,
            clamps,
            max_norm_sq: opts.max_state_norm * opts.max_state_norm,
            diverged: false,
            steps: 0,
            kernel: GemvKernel::from_env(),
            sys,
        };
        p.reset_to_trim();
        Ok(p)
    }

    /// Advances one step with the absolute surface commands `u_cmd` (rad, one per surface),
    /// writing y_k+1 (model outputs, then `delta_<surface>`) to `y` (length
    /// [`n_outputs`](Self::n_outputs)). Allocation-free; no clock, no I/O.
    ///
    /// On [`StepOutcome::Diverged`] / [`StepOutcome::InvalidInput`] the state is not advanced and
    /// `y` receives the last finite outputs.
    #[inline]
    pub fn step(&mut self, u_cmd: &[f64], y: &mut [f64]) -> StepOutcome {
        self.step_with_gust(u_cmd, &[], y)
    }

    /// As [`step`](Self::step), with the gust angles' rates `gust_rate` (rad/s, one per gust
    /// axis of the model, held over the step; empty = 0): the gust angle is the plant's state,
    /// so a rate (g_k+1 − g_k)/dt puts it exactly on a sampled gust profile at every step.
    #[inline]
    pub fn step_with_gust(&mut self, u_cmd: &[f64], gust_rate: &[f64], y: &mut [f64]) -> StepOutcome {
        let n = self.n;
        let nc = self.trim.len();
        let ng = self.m - nc;
        assert_eq!(y.len(), self.y.len(), "output buffer length");
        if self.diverged {
            y.copy_from_slice(&self.y);
            return StepOutcome::Diverged;
        }
        let bad_gust = !(gust_rate.is_empty() || gust_rate.len() == ng) || gust_rate.iter().any(|v| !v.is_finite());
        if u_cmd.len() != nc || u_cmd.iter().any(|v| !v.is_finite()) || bad_gust {
            y.copy_from_slice(&self.y);
            return StepOutcome::InvalidInput;
        }
        // Current [x; u]: the command enters the z vector (perturbation about trim).
        let (zc, zg) = self.z[n..].split_at_mut(nc);
        for ((zu, &uc), &t) in zc.iter_mut().zip(u_cmd).zip(&self.trim) {
            *zu = uc - t;
        }
        if gust_rate.is_empty() {
            zg.fill(0.0);
        } else {
            zg.copy_from_slice(gust_rate);
        }
        let (xn, un) = self.zn.split_at_mut(n);
        self.kernel.gemv(xn, &self.g, &self.z);
        un.copy_from_slice(&self.z[n..]);
        let mut saturated = false;
        for c in &self.clamps {
            saturated |= c.apply(xn);
        }
        if state_diverged(xn, self.max_norm_sq) {
            return self.diverge(y);
        }
        self.out_map.eval(&self.kernel, &self.zn, &mut self.yn);
        if self.yn.iter().any(|v| !v.is_finite()) {
            return self.diverge(y);
        }
        std::mem::swap(&mut self.z, &mut self.zn);
        self.y.copy_from_slice(&self.yn);
        y.copy_from_slice(&self.yn);
        self.steps += 1;
        if saturated {
            StepOutcome::Saturated
        } else {
            StepOutcome::Ok
        }
    }

    #[cold]
    fn diverge(&mut self, y: &mut [f64]) -> StepOutcome {
        self.diverged = true;
        y.copy_from_slice(&self.y);
        StepOutcome::Diverged
    }

    /// x_i ← Σ_j m[r][c] x_j over the model states `idx` (combined-state indices): a change of
    /// coordinates of part of the state (e.g. the rigid-body coordinates at a new trim), then
    /// the outputs. Allocation-free.
    pub fn transform_states(&mut self, idx: &[usize; 12], m: &[[f64; 12]; 12]) {
        let mut x = [0.0; 12];
        for (k, &i) in idx.iter().enumerate() {
            x[k] = self.z[i];
        }
        for (r, &i) in idx.iter().enumerate() {
            self.z[i] = (0..12).map(|c| m[r][c] * x[c]).sum();
        }
        if !self.diverged {
            self.recompute_outputs();
        }
    }

    /// Sets the trim part (V0, α0, θ0) of the total outputs, e.g. to the flight condition a
    /// schedule has reached between two model updates; no effect without totals. Takes effect
    /// with the next step's outputs. Allocation-free.
    pub fn set_total_trim(&mut self, v0_m_s: f64, alpha0_rad: f64, theta0_rad: f64) {
        if let Some(t) = &mut self.out_map.totals {
            t.trim = [v0_m_s, alpha0_rad, theta0_rad];
        }
    }

    /// Takes over the model of `next` (the same model at another flight condition: same
    /// states, inputs and outputs) at a step boundary and returns the old one in `next`
    /// (so its memory is freed elsewhere). The state is kept, with one change of coordinates:
    /// each actuator's position perturbation is re-expressed about the new trim deflection
    /// (x_δ ← x_δ + trim_old − trim_new), so the absolute surface positions do not move; the
    /// rates, modes and lag states carry over as they are. Then the outputs are evaluated with
    /// the new output map. Refused (nothing changed) when the two plants are not the same
    /// model. Allocation-free.
    pub fn adopt(&mut self, next: &mut DiscretePlant) -> Result<(), PlantError> {
        if next.n != self.n
            || next.m != self.m
            || next.y.len() != self.y.len()
            || next.sys.actuator_offsets != self.sys.actuator_offsets
            || next.sys.state_names != self.sys.state_names
        {
            return Err(PlantError::Model(
                "the new flight condition's model has other states, inputs or outputs".into(),
            ));
        }
        for (c, &o) in self.sys.actuator_offsets.iter().enumerate() {
            let shift = self.trim[c] - next.trim[c];
            self.z[o] += shift;
            // the held command (absolute) is unchanged too
            self.z[self.n + c] += shift;
        }
        std::mem::swap(&mut self.sys, &mut next.sys);
        std::mem::swap(&mut self.phi, &mut next.phi);
        std::mem::swap(&mut self.gamma, &mut next.gamma);
        std::mem::swap(&mut self.eigs, &mut next.eigs);
        std::mem::swap(&mut self.radius, &mut next.radius);
        std::mem::swap(&mut self.unstable, &mut next.unstable);
        std::mem::swap(&mut self.g, &mut next.g);
        std::mem::swap(&mut self.h, &mut next.h);
        std::mem::swap(&mut self.out_map, &mut next.out_map);
        std::mem::swap(&mut self.trim, &mut next.trim);
        std::mem::swap(&mut self.clamps, &mut next.clamps);
        std::mem::swap(&mut self.opts, &mut next.opts);
        self.max_norm_sq = self.opts.max_state_norm * self.opts.max_state_norm;
        if !self.diverged {
            self.recompute_outputs();
        }
        Ok(())
    }

    /// The mat-vec kernel this plant steps with (chosen at build: the fastest this CPU runs, or
    /// what `AEROPLANT_KERNEL` names; see [`super::kernels`]).
    pub fn kernel(&self) -> KernelKind {
        self.kernel.kind()
    }

    /// Steps with `kind` from now on (e.g. [`KernelKind::Baseline`] for results that are the
    /// same on every x86-64 CPU). Refused, nothing changed, when this CPU does not run it. The
    /// outputs are re-evaluated with the new kernel.
    pub fn set_kernel(&mut self, kind: KernelKind) -> Result<(), PlantError> {
        let k = GemvKernel::new(kind)
            .ok_or_else(|| PlantError::Model(format!("this CPU does not run the {} kernel", kind.name())))?;
        self.kernel = k;
        if !self.diverged {
            self.recompute_outputs();
        }
        Ok(())
    }

    /// Bytes of matrix a step reads: [Φ | Γ] and the dense rows of [C | D] (the rows that copy
    /// one state are not a product), 8 per entry.
    pub fn matrix_bytes_per_step(&self) -> usize {
        8 * (self.g.len() + self.out_map.hd.len())
    }

    /// What a [`super::batch::BatchPlant`] reuses: the kernel, [Φ | Γ], the output map, the
    /// clamps, the trim, ‖x‖² bound, and the current [x; u].
    #[allow(clippy::type_complexity)]
    pub(crate) fn parts(&self) -> (GemvKernel, &[f64], &OutputMap, &[ActuatorClamp], &[f64], f64, &[f64], &[f64]) {
        (self.kernel, &self.g, &self.out_map, &self.clamps, &self.trim, self.max_norm_sq, &self.z, &self.y)
    }

    /// [Φ | Γ], column-major, n × (n + m): the matrix of the state update.
    pub fn state_update_matrix(&self) -> &[f64] {
        &self.g
    }

    /// Back to trim: zero perturbation state, command held at trim, divergence cleared, step
    /// counter 0. Allocation-free.
    pub fn reset_to_trim(&mut self) {
        self.z.fill(0.0);
        self.zn.fill(0.0);
        self.diverged = false;
        self.steps = 0;
        self.recompute_outputs();
    }

    fn recompute_outputs(&mut self) {
        self.out_map.eval(&self.kernel, &self.z, &mut self.y);
    }

    /// Sets an initial condition through the output map: for output i with state row cᵢ
    /// (row i of C), the minimal-norm state perturbation Δx = cᵢᵀ (v − yᵢ) / ‖cᵢ‖² makes
    /// yᵢ = v exactly (with the currently held command in the feedthrough). For outputs that are
    /// a single state (θ, β, ξ, δ …) this sets just that state; for combinations it spreads the
    /// change over the states involved in proportion to their weights, and other outputs
    /// sharing those states move too. Successive calls on outputs with disjoint state support
    /// (the usual case) compose. Actuator limits are enforced for `delta_<surface>` (refused if
    /// outside); for other outputs an actuator state touched by Δx is not re-clamped.
    /// Allocation-free.
    pub fn set_state_by_output_name(&mut self, name: &str, value: f64) -> Result<(), IcError> {
        let i = self.output_index(name).ok_or(IcError::UnknownOutput)?;
        self.set_state_by_output_index(i, value)
    }

    /// As [`set_state_by_output_name`](Self::set_state_by_output_name), by output index.
    pub fn set_state_by_output_index(&mut self, i: usize, value: f64) -> Result<(), IcError> {
        if i >= self.y.len() {
            return Err(IcError::UnknownOutput);
        }
        if self.diverged {
            return Err(IcError::Diverged);
        }
        if !value.is_finite() {
            return Err(IcError::NonFinite);
        }
        let off = self.sys.delta_output_offset;
        if i >= off && i < off + self.trim.len() {
            let l = self.sys.actuators[i - off].limits;
            if !l.contains(value) {
                return Err(IcError::OutOfLimits { min: l.min, max: l.max });
            }
        }
        let (n, ny) = (self.n, self.y.len());
        let row = |j: usize| self.h[j * ny + i];
        let nrm2: f64 = (0..n).map(|j| row(j) * row(j)).sum();
        if nrm2 == 0.0 {
            return Err(IcError::NotStateDependent);
        }
        let delta = value - self.y[i];
        let s = delta / nrm2;
        let mut norm_sq = 0.0;
        for j in 0..n {
            let v = self.z[j] + row(j) * s;
            self.zn[j] = v;
            norm_sq += v * v;
        }
        if !norm_sq.is_finite() || norm_sq > self.max_norm_sq {
            return Err(IcError::ExceedsStateNorm);
        }
        let (z, zn) = (&mut self.z, &self.zn);
        z[..n].copy_from_slice(&zn[..n]);
        self.recompute_outputs();
        // A pure state output is hit exactly; for a weighted row this is exact up to rounding.
        Ok(())
    }

    /// Current outputs (last finite), same layout as `step`'s `y`.
    pub fn outputs(&self) -> &[f64] {
        &self.y
    }
    /// Copies the current outputs into `y` (allocation-free).
    pub fn write_outputs(&self, y: &mut [f64]) {
        y.copy_from_slice(&self.y);
    }
    /// Current state x (perturbation; actuator states first).
    pub fn state(&self) -> &[f64] {
        &self.z[..self.n]
    }
    /// Held command of the last step (absolute, rad); trim after a reset.
    pub fn last_command(&self, out: &mut [f64]) {
        for ((o, &u), &t) in out.iter_mut().zip(&self.z[self.n..]).zip(&self.trim) {
            *o = u + t;
        }
    }
    pub fn is_diverged(&self) -> bool {
        self.diverged
    }
    /// Steps taken since construction / the last reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn n_states(&self) -> usize {
        self.n
    }
    /// Number of command inputs (= surfaces).
    /// Surface commands per step (the gust inputs, if any, come separately).
    pub fn n_inputs(&self) -> usize {
        self.trim.len()
    }
    /// Gust axes of the model (`w_gust`, `v_gust`), the order of
    /// [`step_with_gust`](Self::step_with_gust)'s rates.
    pub fn gusts(&self) -> &[String] {
        &self.sys.gusts
    }
    /// Sets the gust angles (rad, one per gust axis; the plant's gust states), e.g. to the
    /// sample at t = 0 of a turbulence field the plant starts in. Allocation-free.
    pub fn set_gust_angles(&mut self, angles: &[f64]) {
        let ng = self.sys.gusts.len();
        let off = self.n - ng;
        for (z, &a) in self.z[off..self.n].iter_mut().zip(angles) {
            *z = a;
        }
        self.recompute_outputs();
    }
    /// The gust angles now (rad, one per gust axis; the plant's gust states).
    pub fn gust_angles(&self) -> &[f64] {
        let ng = self.sys.gusts.len();
        &self.z[self.n - ng..self.n]
    }
    /// Moves the gust angles to `angles` (rad, one per gust axis) as a jump of the angle in
    /// time: the angle's rate is then an impulse Δg·δ(t), so every state the rate drives jumps
    /// by the continuous B column of that rate times Δg (the gust's apparent-mass and lag
    /// terms), and the angle state lands exactly on `angles`. This is the exact response of the
    /// continuous plant to a step of the gust angle; [`set_gust_angles`](Self::set_gust_angles)
    /// moves the angles alone (an initial condition). An axis whose angle does not change is
    /// left untouched. Allocation-free.
    pub fn jump_gust_angles(&mut self, angles: &[f64]) {
        let (n, nc, ng) = (self.n, self.trim.len(), self.sys.gusts.len());
        let off = n - ng;
        for (k, &a) in angles.iter().enumerate().take(ng) {
            let dg = a - self.z[off + k];
            if dg == 0.0 || !dg.is_finite() {
                continue;
            }
            let col = self.sys.b.column(nc + k);
            for (z, &b) in self.z[..n].iter_mut().zip(col.iter()) {
                *z += b * dg;
            }
            self.z[off + k] = a;
        }
        self.recompute_outputs();
    }
    pub fn n_outputs(&self) -> usize {
        self.y.len()
    }
    pub fn dt_s(&self) -> f64 {
        self.opts.dt_s
    }
    pub fn options(&self) -> &PlantOptions {
        &self.opts
    }
    pub fn surfaces(&self) -> &[String] {
        &self.sys.surfaces
    }
    pub fn outputs_signals(&self) -> &[Signal] {
        &self.sys.outputs
    }
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.sys.outputs.iter().position(|s| s.name == name)
    }
    /// Trim deflections (absolute, rad), the command that holds the plant at trim.
    pub fn trim_command(&self) -> &[f64] {
        &self.trim
    }
    pub fn actuators(&self) -> &[ActuatorSpec] {
        &self.sys.actuators
    }
    pub fn combined(&self) -> &CombinedSystem {
        &self.sys
    }
    pub fn phi(&self) -> &DMatrix<f64> {
        &self.phi
    }
    pub fn gamma(&self) -> &DMatrix<f64> {
        &self.gamma
    }
    /// Eigenvalues of Φ.
    pub fn discrete_eigenvalues(&self) -> &[Complex<f64>] {
        &self.eigs
    }
    /// ρ(Φ).
    pub fn spectral_radius(&self) -> f64 {
        self.radius
    }

    /// Static description (sizes, dt, spectral radius, names, actuators).
    /// The unstable open-loop roots this plant runs with (named; see `stability`).
    pub fn unstable_modes(&self) -> &[super::stability::UnstableMode] {
        &self.unstable
    }

    pub fn info(&self) -> PlantInfo {
        use super::actuator::ActuatorDynamics as Dy;
        PlantInfo {
            n_states: self.n,
            n_actuator_states: self.sys.n_actuator_states,
            n_inputs: self.m,
            n_outputs: self.y.len(),
            dt_s: self.opts.dt_s,
            spectral_radius: self.radius,
            n_unstable_eigenvalues: self.eigs.iter().filter(|z| z.norm() > 1.0 + SPECTRAL_RADIUS_TOL).count(),
            unstable_modes: self.unstable.clone(),
            allow_unstable: self.opts.allow_unstable,
            max_state_norm: self.opts.max_state_norm,
            surfaces: self.sys.surfaces.clone(),
            outputs: self.sys.outputs.clone(),
            state_names: self.sys.state_names.clone(),
            actuators: self
                .sys
                .surfaces
                .iter()
                .zip(&self.sys.actuators)
                .map(|(s, a)| ActuatorInfo {
                    surface: s.clone(),
                    order: a.dynamics.order(),
                    coefficients: match a.dynamics {
                        Dy::ThirdOrder { a0, a1, a2 } => vec![a0, a1, a2],
                        Dy::SecondOrder { wn, zeta } => vec![wn, zeta],
                        Dy::FirstOrder { tau_s } => vec![tau_s],
                    },
                    min_rad: a.limits.min,
                    max_rad: a.limits.max,
                    rate_rad_s: a.limits.rate,
                    trim_rad: a.trim,
                })
                .collect(),
        }
    }
}
