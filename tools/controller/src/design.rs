//! Gain design (feature `design`): LQR on the recovered stability-axis 4×4 models of the
//! quasi-steady rigid-body (flight-dynamics) model, through a pseudo-inverse mixer, and the
//! closed-loop checks on the full models.
//!
//! # Method
//!
//! 1. **Design model.** `male-uav`, scenario flight-dynamics (rigid, quasi-steady), recovered to
//!    stability axes by `aeroplant::analysis::recover`: (u, w, q, θ) and (β, p, r, φ) with the
//!    δ columns of B (δ̇, δ̈ columns are not used; they are zero for this case's derivatives).
//! 2. **Mixer.** B_rot (3 × 4) = the rows q̇, ṗ, ṙ of the δ columns. M = B_rotᵀ (B_rot B_rotᵀ)⁻¹,
//!    the Moore–Penrose pseudo-inverse (B_rot has full row rank): the minimum-norm deflections
//!    that produce a demanded angular acceleration v = (q̇, ṗ, ṙ) with B_rot M = I, so each
//!    demand produces no angular acceleration about the other two axes.
//! 3. **LQR** per plane on the virtual inputs, B_v = B_δ M (longitudinal: the q̇ column;
//!    lateral: the ṗ, ṙ columns), Bryson weights Q = diag(1/x_max²), R = diag(1/v_max²).
//!    The continuous algebraic Riccati equation AᵀX + XA − XBR⁻¹BᵀX + Q = 0 is solved by the
//!    matrix sign function of the Hamiltonian (Newton iteration with determinant scaling),
//!    X from the stable invariant subspace ([W₁₂; W₂₂ + I] X = −[W₁₁ + I; W₂₁], least squares),
//!    and K = R⁻¹BᵀX. The residual is reported.
//! 4. **Reference input** (Franklin–Powell form v = N_u r − K (x − N_x r)): (N_x, N_u) put the
//!    equilibrium at the attitude reference. Longitudinal: the short-term equilibrium with the
//!    forward speed frozen (u = 0; ẇ = q̇ = θ̇ = 0, θ = θ_ref), because the true steady state
//!    of a pitch-attitude change without thrust is a new speed (−190 m/s per rad here), reached
//!    through the slow speed root, which a doublet must not aim for. Lateral: the full
//!    equilibrium of a bank angle, minimum norm over the two demands (φ_ref = 0 in the scenario).
//! 5. **Checks** (all closed-loop roots in the left half plane): the two 4×4 loops; the full
//!    12-state rigid model (the coupled planes, the position/heading kinematics) with the same
//!    gains; the same model with the third-order actuators of the HIL plant configuration; the
//!    aeroelastic model with six elastic modes and 64 lag states, without and with actuators;
//!    and the discrete closed loops at the plant rate (eig(Φ − Γ K C) inside the unit circle).
//!    The four kinematic roots x, z, y, ψ (pure integrators that no attitude law feeds back)
//!    stay at 0 and are reported separately.

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};
use clap::Parser;
use nalgebra::{Complex, DMatrix, DVector};

use aeroplant::analysis::recover::recover;
use aeroplant::artifact::ModelArtifact;
use aeroplant::cli::model_args::ModelArgs;
use aeroplant::config::PlantSpec;
use aeroplant::plant::{combine, eigenvalues_balanced, zoh, ActuatorSpec};
use aeroplant::statespace::ContinuousModel;
use aeroplant::unified::aeroelastic::ElasticSelection;
use aeroplant::unified::Scenario;

use crate::{DesignInfo, Gains, Kinematics, Mixer, PlaneGains, ScenarioSpec, LAT_STATES, LON_STATES};

/// Bryson limits of the LQR weights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// Longitudinal state limits (u m/s, w m/s, q rad/s, θ rad).
    pub lon_x_max: [f64; 4],
    /// Pitch-acceleration demand limit, rad/s².
    pub lon_v_max: f64,
    /// Lateral state limits (β rad, p rad/s, r rad/s, φ rad).
    pub lat_x_max: [f64; 4],
    /// Roll / yaw acceleration demand limits, rad/s².
    pub lat_v_max: [f64; 2],
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            lon_x_max: [5.0, 3.0, 0.3, 0.03],
            lon_v_max: 0.5,
            lat_x_max: [0.05, 1.0, 0.2, 0.05],
            lat_v_max: [0.5, 0.3],
        }
    }
}

/// Solution of a continuous algebraic Riccati equation.
#[derive(Debug, Clone)]
pub struct Care {
    pub x: DMatrix<f64>,
    /// ‖AᵀX + XA − XBR⁻¹BᵀX + Q‖_F / ‖Q‖_F.
    pub rel_residual: f64,
    pub iterations: usize,
}

/// AᵀX + XA − XBR⁻¹BᵀX + Q = 0 via the matrix sign function of the Hamiltonian.
pub fn care(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<Care> {
    let n = a.nrows();
    let rinv = r.clone().try_inverse().ok_or_else(|| anyhow!("R is singular"))?;
    let g = b * &rinv * b.transpose();
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let mut z = h;
    let mut iterations = 0;
    for it in 0..100 {
        iterations = it + 1;
        let lu = z.clone().lu();
        let det = lu.determinant();
        let zinv = lu.try_inverse().ok_or_else(|| anyhow!("sign iteration: Hamiltonian has imaginary-axis roots"))?;
        let c = if det.is_finite() && det != 0.0 { det.abs().powf(-1.0 / (2 * n) as f64) } else { 1.0 };
        let zn = (&z * c + &zinv / c) * 0.5;
        let delta = (&zn - &z).norm() / zn.norm();
        z = zn;
        if delta < 1e-14 {
            break;
        }
    }
    let w11 = z.view((0, 0), (n, n)).into_owned();
    let w12 = z.view((0, n), (n, n)).into_owned();
    let w21 = z.view((n, 0), (n, n)).into_owned();
    let w22 = z.view((n, n), (n, n)).into_owned();
    let id = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w12);
    lhs.view_mut((n, 0), (n, n)).copy_from(&(&w22 + &id));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(&w11 + &id)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-&w21));
    let x = lhs.svd(true, true).solve(&rhs, 1e-14).map_err(|e| anyhow!("CARE least squares: {e}"))?;
    let x = (&x + x.transpose()) * 0.5;
    let res = a.transpose() * &x + &x * a - &x * &g * &x + q;
    Ok(Care { rel_residual: res.norm() / q.norm(), x, iterations })
}

/// LQR gain K = R⁻¹BᵀX (u = −K x) and the CARE solution.
pub fn lqr(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<(DMatrix<f64>, Care)> {
    let c = care(a, b, q, r)?;
    let rinv = r.clone().try_inverse().ok_or_else(|| anyhow!("R is singular"))?;
    Ok((rinv * b.transpose() * &c.x, c))
}

/// Moore–Penrose pseudo-inverse of a full-row-rank matrix: Bᵀ(BBᵀ)⁻¹.
pub fn right_pseudo_inverse(b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let bbt = b * b.transpose();
    let inv = bbt.try_inverse().ok_or_else(|| anyhow!("control effectiveness is rank deficient"))?;
    Ok(b.transpose() * inv)
}

/// Reference input: the minimum-norm (N_x, N_u) with N_x[attitude] = 1, N_x[frozen] = 0 and
/// (A N_x + B N_u)[i] = 0 for every state i not in `frozen`: the equilibrium of the states that
/// are not frozen, with the frozen ones held at zero. Freezing the forward speed gives the
/// short-term attitude equilibrium (the true steady state of a θ change without thrust is a
/// new speed, reached through the slow speed root; a doublet must not aim for it).
pub fn reference_input(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    attitude: usize,
    frozen: &[usize],
) -> Result<(DVector<f64>, DVector<f64>)> {
    let (n, m) = (a.nrows(), b.ncols());
    let rows: Vec<usize> = (0..n).filter(|i| !frozen.contains(i)).collect();
    let cols: Vec<usize> = (0..n).filter(|i| !frozen.contains(i)).collect();
    let (nr, nc) = (rows.len(), cols.len());
    let mut lhs = DMatrix::<f64>::zeros(nr + 1, nc + m);
    for (ri, &i) in rows.iter().enumerate() {
        for (ci, &j) in cols.iter().enumerate() {
            lhs[(ri, ci)] = a[(i, j)];
        }
        for j in 0..m {
            lhs[(ri, nc + j)] = b[(i, j)];
        }
    }
    let att = cols.iter().position(|&j| j == attitude).ok_or_else(|| anyhow!("the attitude state is frozen"))?;
    lhs[(nr, att)] = 1.0;
    let mut rhs = DVector::<f64>::zeros(nr + 1);
    rhs[nr] = 1.0;
    let s = lhs.clone().svd(true, true).solve(&rhs, 1e-12).map_err(|e| anyhow!("reference input: {e}"))?;
    let res = (&lhs * &s - &rhs).norm();
    if res > 1e-9 {
        bail!("reference input: no equilibrium with the attitude at the reference (residual {res:e})");
    }
    // Entries at rounding level (|x| < 1e-12) are exact zeros of the equilibrium (e.g. w and
    // q_dot for a frozen-speed θ change at γ0 = 0, where θ enters only u_dot).
    let clean = |x: f64| if x.abs() < 1e-12 { 0.0 } else { x };
    let mut nx = DVector::<f64>::zeros(n);
    for (ci, &j) in cols.iter().enumerate() {
        nx[j] = clean(s[ci]);
    }
    Ok((nx, s.rows(nc, m).map(clean)))
}

/// The kinematic integrators of the full models (x, z, y, ψ): no attitude law feeds them back,
/// so they stay at λ = 0 (z = 1) in closed loop.
pub const N_KINEMATIC: usize = 4;
/// A root counted as kinematic must be this close to 0 (continuous, |λ|) or to 1 (discrete,
/// |z − 1|). The y–ψ pair is a Jordan block, so rounding moves it by ~√ε·‖A‖, not ε.
pub const KINEMATIC_TOL: f64 = 1e-5;

/// A model-level closed loop's roots.
#[derive(Debug, Clone)]
pub struct LoopRoots {
    pub label: String,
    pub n_states: usize,
    /// Sorted by |λ|.
    pub roots: Vec<Complex<f64>>,
    /// The kinematic roots (the `n_kinematic` smallest), excluded from `max_re`.
    pub kinematic: Vec<Complex<f64>>,
    /// Largest real part of the other roots.
    pub max_re: f64,
}

impl LoopRoots {
    pub fn new(label: impl Into<String>, roots: Vec<Complex<f64>>, n_kinematic: usize) -> Self {
        let mut roots = roots;
        roots.sort_by(|a, b| a.norm().total_cmp(&b.norm()).then(b.im.total_cmp(&a.im)));
        let kinematic = roots[..n_kinematic.min(roots.len())].to_vec();
        let max_re = roots[kinematic.len()..].iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        Self { label: label.into(), n_states: roots.len(), roots, kinematic, max_re }
    }

    /// Largest |λ| of the kinematic roots.
    pub fn kinematic_max(&self) -> f64 {
        self.kinematic.iter().map(|z| z.norm()).fold(0.0, f64::max)
    }

    /// All non-kinematic roots in the open left half plane, the kinematic ones at 0.
    pub fn stable(&self) -> bool {
        self.max_re < 0.0 && self.kinematic_max() < KINEMATIC_TOL
    }

    /// The non-kinematic roots.
    pub fn dynamic(&self) -> &[Complex<f64>] {
        &self.roots[self.kinematic.len()..]
    }
}

/// Discrete closed loop at the plant rate.
#[derive(Debug, Clone)]
pub struct DiscreteRoots {
    pub label: String,
    pub dt_s: f64,
    pub n_states: usize,
    /// Largest |z| of the roots other than the kinematic ones.
    pub max_abs_z: f64,
    /// Largest |z − 1| of the kinematic roots.
    pub kinematic_max: f64,
}

impl DiscreteRoots {
    pub fn stable(&self) -> bool {
        self.max_abs_z < 1.0 && self.kinematic_max < KINEMATIC_TOL
    }
}

/// The output-feedback matrix of the law on the 8 rigid-body outputs: v = −K8 y8 (3 × 8),
/// so δ = −M K8 y8 (the reference terms do not change the roots).
pub fn k8(g: &Gains) -> DMatrix<f64> {
    let mut k = DMatrix::<f64>::zeros(3, 8);
    for j in 0..4 {
        k[(0, j)] = g.longitudinal.k[0][j];
        k[(1, 4 + j)] = g.lateral.k[0][j];
        k[(2, 4 + j)] = g.lateral.k[1][j];
    }
    k
}

pub fn mixer_matrix(g: &Gains) -> DMatrix<f64> {
    DMatrix::from_fn(g.mixer.matrix.len(), 3, |i, j| g.mixer.matrix[i][j])
}

/// Rows of `c` for the 8 rigid-body outputs of a model (by name).
fn rigid_rows(outputs: &[String]) -> Result<Vec<usize>> {
    LON_STATES
        .iter()
        .chain(LAT_STATES.iter())
        .map(|n| outputs.iter().position(|o| o == n).ok_or_else(|| anyhow!("model has no output '{n}'")))
        .collect()
}

/// Closed-loop A of ẋ = A x + B u, y = C x + D u with u = −F y (F over all outputs):
/// A − B (I + F D)⁻¹ F C.
fn close(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    f: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let m = b.ncols();
    let s = (DMatrix::<f64>::identity(m, m) + f * d).try_inverse().ok_or_else(|| anyhow!("I + F D singular"))?;
    Ok(a - b * s * f * c)
}

/// The gain F (channels × outputs) of δ = −F y for a model's output list; the engine's
/// throttle, which the law holds at trim, has a zero row.
fn feedback_over(outputs: &[String], g: &Gains, channels: &[String]) -> Result<DMatrix<f64>> {
    let surfaces = crate::law_surfaces(channels);
    if surfaces != g.design.surfaces {
        bail!("model surfaces {surfaces:?} differ from the design's {:?}", g.design.surfaces);
    }
    let rows = rigid_rows(outputs)?;
    let mk = mixer_matrix(g) * k8(g);
    let mut f = DMatrix::<f64>::zeros(channels.len(), outputs.len());
    for (j, &r) in rows.iter().enumerate() {
        for i in 0..surfaces.len() {
            f[(i, r)] = mk[(i, j)];
        }
    }
    Ok(f)
}

fn names(s: &[aeroplant::statespace::Signal]) -> Vec<String> {
    s.iter().map(|x| x.name.clone()).collect()
}

/// Closed loop of a model without actuators (δ = command, δ̇ = δ̈ = 0).
pub fn model_loop(label: &str, m: &ContinuousModel, g: &Gains) -> Result<LoopRoots> {
    let nc = m.n_surfaces();
    let b = m.b.columns(0, nc).into_owned();
    let d = m.d.columns(0, nc).into_owned();
    let f = feedback_over(&names(&m.outputs), g, &m.surfaces)?;
    let acl = close(&m.a, &b, &m.c, &d, &f)?;
    let ev = eigenvalues_balanced(&acl).map_err(|e| anyhow!("{label}: {e}"))?;
    Ok(LoopRoots::new(label, ev, N_KINEMATIC))
}

/// The combined system without its gust inputs and gust-angle states (the last states and
/// inputs): the loop is closed on the surfaces; a gust is a disturbance, not part of the loop's
/// roots (its integrator would only add zero roots).
fn without_gusts(mut sys: aeroplant::plant::discrete::CombinedSystem) -> aeroplant::plant::discrete::CombinedSystem {
    let ng = sys.gusts.len();
    if ng == 0 {
        return sys;
    }
    let (n, nc) = (sys.a.nrows() - ng, sys.surfaces.len());
    sys.a = sys.a.view((0, 0), (n, n)).into_owned();
    sys.b = sys.b.view((0, 0), (n, nc)).into_owned();
    sys.c = sys.c.columns(0, n).into_owned();
    sys.d = sys.d.columns(0, nc).into_owned();
    sys.state_names.truncate(n);
    sys.gusts.clear();
    sys
}

/// Closed loop of a model with actuators (the plant's combined system, input δ_cmd).
pub fn actuated_loop(label: &str, m: &ContinuousModel, act: &[ActuatorSpec], g: &Gains) -> Result<LoopRoots> {
    let sys = without_gusts(combine(m, act).map_err(|e| anyhow!("{label}: {e}"))?);
    let f = feedback_over(&names(&sys.outputs), g, &sys.surfaces)?;
    let acl = close(&sys.a, &sys.b, &sys.c, &sys.d, &f)?;
    let ev = eigenvalues_balanced(&acl).map_err(|e| anyhow!("{label}: {e}"))?;
    Ok(LoopRoots::new(label, ev, N_KINEMATIC))
}

/// Discrete closed loop at `dt`: x⁺ = Φ x + Γ u, u_k = −F y_k, y_k = C x_k (D = 0 on the
/// rigid-body outputs is checked).
pub fn discrete_loop(
    label: &str,
    m: &ContinuousModel,
    act: &[ActuatorSpec],
    g: &Gains,
    dt: f64,
) -> Result<DiscreteRoots> {
    let sys = without_gusts(combine(m, act).map_err(|e| anyhow!("{label}: {e}"))?);
    let f = feedback_over(&names(&sys.outputs), g, &sys.surfaces)?;
    if (&f * &sys.d).amax() != 0.0 {
        bail!("{label}: feedthrough on the fed-back outputs (second-order actuators?) is not handled");
    }
    let (phi, gamma) = zoh(&sys.a, &sys.b, dt);
    let acl = &phi - &gamma * &f * &sys.c;
    let mut ev = eigenvalues_balanced(&acl).map_err(|e| anyhow!("{label}: {e}"))?;
    let one = Complex::new(1.0, 0.0);
    ev.sort_by(|a, b| (a - one).norm().total_cmp(&(b - one).norm()));
    let kinematic_max = ev[..N_KINEMATIC].iter().map(|z| (z - one).norm()).fold(0.0, f64::max);
    let max_abs_z = ev[N_KINEMATIC..].iter().map(|z| z.norm()).fold(0.0, f64::max);
    Ok(DiscreteRoots { label: label.into(), dt_s: dt, n_states: ev.len(), max_abs_z, kinematic_max })
}

#[derive(Parser)]
struct ArgsWrap {
    #[command(flatten)]
    m: ModelArgs,
}

/// Model options as the CLI would parse them (`aeroplant assemble <case> <args...>`).
pub fn model_args(args: &[&str]) -> Result<ModelArgs> {
    let it = std::iter::once("aeroplant").chain(args.iter().copied());
    Ok(ArgsWrap::try_parse_from(it).context("model options")?.m)
}

/// The artifact `aeroplant assemble <case> <args...>` writes, in memory.
pub fn assemble(case_dir: &Path, args: &[&str]) -> Result<ModelArtifact> {
    Ok(aeroplant::cli::export::assemble_artifact(case_dir, &model_args(args)?)?.0)
}

/// Everything the design produced.
#[derive(Debug, Clone)]
pub struct Design {
    pub gains: Gains,
    pub weights: Weights,
    pub a_lon: DMatrix<f64>,
    pub b_lon_v: DMatrix<f64>,
    pub a_lat: DMatrix<f64>,
    pub b_lat_v: DMatrix<f64>,
    /// B_rot (3 × 4): q̇, ṗ, ṙ per surface deflection.
    pub b_rot: DMatrix<f64>,
    pub care_residual: [f64; 2],
    pub lon_4x4: LoopRoots,
    pub lat_4x4: LoopRoots,
    pub open_lon: Vec<Complex<f64>>,
    pub open_lat: Vec<Complex<f64>>,
    /// Cross-coupling of the mixer on the design model: largest |lateral row of B_δ M_q| etc.
    pub coupling: [f64; 2],
}

/// The design on the flight-dynamics scenario of `case_dir`.
pub fn design(case_dir: &Path, w: &Weights, scenario: ScenarioSpec) -> Result<Design> {
    let loaded = aeroplant::spec::load(case_dir)?;
    let spec = aeroplant::spec::ModelOptions::scenario("flight-dynamics").validate()?;
    let res = aeroplant::spec::build_with(&loaded, &spec, Scenario::FlightDynamics, ElasticSelection::All)?.result;
    let rec = recover(&res.assembled).ok_or_else(|| anyhow!("flight-dynamics model has no unit rigid modes"))?;
    // The control surfaces (the first channels); an engine's throttle is held at trim.
    let surfaces = crate::law_surfaces(&res.assembled.model.surfaces);
    let nc = surfaces.len();
    let bl = rec.b_long.columns(0, nc).into_owned();
    let bt = rec.b_lat.columns(0, nc).into_owned();
    // Angular-acceleration rows: q̇ (longitudinal row 2), ṗ, ṙ (lateral rows 1, 2).
    let mut b_rot = DMatrix::<f64>::zeros(3, nc);
    b_rot.row_mut(0).copy_from(&bl.row(2));
    b_rot.row_mut(1).copy_from(&bt.row(1));
    b_rot.row_mut(2).copy_from(&bt.row(2));
    let m = right_pseudo_inverse(&b_rot)?;
    let b_lon_v = &bl * m.columns(0, 1);
    let b_lat_v = &bt * m.columns(1, 2);
    let coupling = [(&bt * m.columns(0, 1)).amax(), (&bl * m.columns(1, 2)).amax()];

    let diag = |v: &[f64]| DMatrix::from_diagonal(&DVector::from_iterator(v.len(), v.iter().map(|x| 1.0 / (x * x))));
    let (k_lon, c_lon) = lqr(&rec.a_long, &b_lon_v, &diag(&w.lon_x_max), &diag(&[w.lon_v_max]))?;
    let (k_lat, c_lat) = lqr(&rec.a_lat, &b_lat_v, &diag(&w.lat_x_max), &diag(&w.lat_v_max))?;
    for (c, what) in [(&c_lon, "longitudinal"), (&c_lat, "lateral")] {
        if c.rel_residual > 1e-9 {
            bail!("{what} CARE residual {:e}", c.rel_residual);
        }
    }
    // Longitudinal: forward speed frozen (short-term attitude equilibrium). Lateral: the full
    // equilibrium of a bank angle (a steady turn), minimum norm over the two demands.
    let (nx_lon, nu_lon) = reference_input(&rec.a_long, &b_lon_v, 3, &[0])?;
    let (nx_lat, nu_lat) = reference_input(&rec.a_lat, &b_lat_v, 3, &[])?;

    let ev = |a: &DMatrix<f64>| eigenvalues_balanced(a).map_err(|e| anyhow!("{e}"));
    let lon_4x4 = LoopRoots::new("longitudinal 4x4", ev(&(&rec.a_long - &b_lon_v * &k_lon))?, 0);
    let lat_4x4 = LoopRoots::new("lateral 4x4", ev(&(&rec.a_lat - &b_lat_v * &k_lat))?, 0);
    let open_lon = ev(&rec.a_long)?;
    let open_lat = ev(&rec.a_lat)?;

    // ψ row of the full stability-axis model: T⁻¹ A T, row 11 (u w q θ β p r φ x z y ψ).
    let t = res.assembled.modal_from_stability.as_ref().ok_or_else(|| anyhow!("no T"))?;
    let a_s = t.clone().lu().solve(&(&res.assembled.model.a * t)).ok_or_else(|| anyhow!("T singular"))?;
    let kin = Kinematics { psi_dot_r: a_s[(11, 6)], psi_dot_p: a_s[(11, 5)] };

    let row4 = |k: &DMatrix<f64>, i: usize| [k[(i, 0)], k[(i, 1)], k[(i, 2)], k[(i, 3)]];
    let v4 = |v: &DVector<f64>| [v[0], v[1], v[2], v[3]];
    let gains = Gains {
        design: DesignInfo {
            case: loaded.case.name.clone(),
            scenario: "flight-dynamics".into(),
            method: "LQR (Hamiltonian sign-function CARE) per plane on the recovered 4x4 stability-axis models, \
                     through the pseudo-inverse (q_dot, p_dot, r_dot) mixer; Franklin-Powell reference input (longitudinal: speed frozen)"
                .into(),
            surfaces: surfaces.clone(),
            rate_hz: scenario.rate_hz,
        },
        mixer: Mixer { matrix: (0..nc).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect() },
        longitudinal: PlaneGains { k: vec![row4(&k_lon, 0)], n_x: v4(&nx_lon), n_u: vec![nu_lon[0]] },
        lateral: PlaneGains {
            k: vec![row4(&k_lat, 0), row4(&k_lat, 1)],
            n_x: v4(&nx_lat),
            n_u: vec![nu_lat[0], nu_lat[1]],
        },
        kinematics: kin,
        scenario,
    };
    Ok(Design {
        gains,
        weights: *w,
        a_lon: rec.a_long,
        b_lon_v,
        a_lat: rec.a_lat,
        b_lat_v,
        b_rot,
        care_residual: [c_lon.rel_residual, c_lat.rel_residual],
        lon_4x4,
        lat_4x4,
        open_lon,
        open_lat,
        coupling,
    })
}

/// The actuators and rate of a plant configuration file.
pub fn plant_actuators(cfg: &PlantSpec, model: &aeroplant::statespace::ContinuousModel) -> Result<Vec<ActuatorSpec>> {
    cfg.actuator_specs(model).map_err(|e| anyhow!("{e}"))
}

/// Formats a root as `-1.2345 ± 2.3456i (wn 2.81, zeta 0.55)`.
pub fn fmt_root(z: &Complex<f64>) -> String {
    let wn = z.norm();
    if z.im.abs() < 1e-12 {
        format!("{:>11.5}", z.re)
    } else {
        let zeta = if wn > 0.0 { -z.re / wn } else { 0.0 };
        format!("{:>11.5} ± {:.5}i (wn {:.4}, zeta {:.4})", z.re, z.im.abs(), wn, zeta)
    }
}

/// Roots with Im ≥ 0 (one of each conjugate pair).
pub fn upper(roots: &[Complex<f64>]) -> Vec<Complex<f64>> {
    roots.iter().copied().filter(|z| z.im >= 0.0).collect()
}

/// Display lines for a root list: every complex root with ωn < 60 rad/s (rigid and elastic
/// range) and every real root with |λ| < 25 rad/s (runs of real roots within 0.5 % merged as
/// "×n"), then one summary line for the rest (lag and actuator roots). `all` lists everything.
pub fn summarize_roots(roots: &[Complex<f64>], all: bool) -> Vec<String> {
    let shown = upper(roots);
    let mut lines = Vec::new();
    let mut rest = Vec::new();
    let mut i = 0;
    while i < shown.len() {
        let z = shown[i];
        let real = z.im.abs() < 1e-12;
        if !all && ((real && z.norm() >= 25.0) || (!real && z.norm() >= 60.0)) {
            rest.push(z);
            i += 1;
            continue;
        }
        if real {
            let mut j = i + 1;
            while j < shown.len() && shown[j].im.abs() < 1e-12 && (shown[j].re - z.re).abs() <= 5e-3 * z.re.abs() {
                j += 1;
            }
            if j - i > 1 {
                lines.push(format!("{} ... {:.5} (x{})", fmt_root(&z), shown[j - 1].re, j - i));
            } else {
                lines.push(fmt_root(&z));
            }
            i = j;
        } else {
            lines.push(fmt_root(&z));
            i += 1;
        }
    }
    if !rest.is_empty() {
        let re_max = rest.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        let wn_min = rest.iter().map(|z| z.norm()).fold(f64::INFINITY, f64::min);
        lines.push(format!(
            "... {} more (lag / actuator roots, |λ| ≥ {wn_min:.1} rad/s), max Re {re_max:.3}",
            rest.len()
        ));
    }
    lines
}
