//! The full pipeline of the paper for a case with structure and aero tables: load the
//! generalized matrices (OP4), select modes, optionally double-match the rigid-body entries of
//! the tabulated Q (so that the table's own low-frequency model equals the derivative model,
//! see [`double_match`]), fit the RFA (Eq. 3, Roger or minimum-state; by default with the
//! range, weights and lags of [`crate::rfa::policy`], chosen from the retained modes and the
//! lowest speed of use), substitute the measured derivatives into the rigid partitions
//! (Sec. IV), and assemble the scenario of Table 1 (Eqs. 6/25) through [`super::build`].
//!
//! After assembly the rigid-body roots that must be zero are checked (ZAERO's RBRED idea): a
//! case with the six unit rigid modes must show exactly four zero roots (x, z, y and heading
//! invariance), any other case one per rigid column of K − qA0 that vanishes; any unstable root
//! dominated by rigid-body motion is reported as spurious.

use std::path::PathBuf;

use nalgebra::{Complex, DMatrix, DVector};
use thiserror::Error;

use super::{derivatives, AeroMatrices, Assembled, AssemblyError, Scenario, Structure};
use crate::model::{Case, ModeKind};
pub use crate::model::{CaseMatrices, MachTable};
use crate::rfa::policy::{FitNeeds, PhysicsFit, PhysicsFitReport};
use crate::rfa::{self, FitOptions, FitReport, GafTable, Rfa, RfaError, SlopeConstraint};

#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("{file}: RFA fit of {what}: {err}")]
    Fit { file: PathBuf, what: String, err: RfaError },
    #[error("case '{case}': {message}")]
    Case { case: String, message: String },
    #[error(transparent)]
    Assembly(#[from] AssemblyError),
}

/// Which elastic modes to keep.
#[derive(Debug, Clone, PartialEq)]
pub enum ElasticSelection {
    All,
    FirstN(usize),
    Names(Vec<String>),
}

/// Options of [`assemble_case`].
#[derive(Debug, Clone)]
pub struct AssemblyOptions {
    pub scenario: Scenario,
    pub elastic: ElasticSelection,
    pub fit: FitOptions,
    /// Rigid rows of A1 fixed from Im Q/k at the smallest k (see [`FitOptions::slope_rows`]):
    /// when true, the fit's slope constraint is set to the rigid rows.
    pub slope_rigid_rows: bool,
    /// Double matching ([`double_match`]) when derivatives are available.
    pub double_matching: bool,
    /// Index into [`CaseMatrices::aero`].
    pub mach_set: usize,
    /// Impose position and heading invariance on the elastic rows (with unit rigid modes).
    pub enforce_invariance: bool,
    /// The physics-chosen fit ([`crate::rfa::policy`]); `None` fits exactly `fit` (with the
    /// older lag-free least squares over the whole table for quasi-steady scenarios).
    pub physics: Option<PhysicsFit>,
    /// Lowest airspeed the model will be used at (sets the fit range). Default: the case's V.
    pub v_min: Option<f64>,
    /// Highest airspeed of use (the physical fit weights cover V_min..V_max). Default: V_min.
    pub v_max: Option<f64>,
    /// Actuator bandwidth, rad/s: the fit range also covers it at V_min.
    pub actuator_bandwidth_rad_s: Option<f64>,
}

impl Default for AssemblyOptions {
    fn default() -> Self {
        AssemblyOptions {
            scenario: Scenario::Aeroelastic,
            elastic: ElasticSelection::All,
            fit: FitOptions::default(),
            slope_rigid_rows: true,
            double_matching: true,
            mach_set: 0,
            enforce_invariance: true,
            physics: Some(PhysicsFit::default()),
            v_min: None,
            v_max: None,
            actuator_bandwidth_rad_s: None,
        }
    }
}

/// Everything assembly produced.
#[derive(Debug, Clone)]
pub struct AssemblyResult {
    pub assembled: Assembled,
    pub mode_idx: Vec<usize>,
    pub structure: Structure,
    pub aero: AeroMatrices,
    pub rfa: Option<Rfa>,
    pub report: Option<FitReport>,
    /// Rigid-row corrections added to the table before the fit (double matching), max |ΔQ|.
    pub double_matching_max_correction: Option<f64>,
    /// Largest relative change made by [`AeroMatrices::enforce_rigid_invariance`].
    pub invariance_max_correction: Option<f64>,
    /// What the physics-chosen fit chose (when it was used).
    pub physics: Option<PhysicsFitReport>,
    /// The gust columns' fit, when the case has them.
    pub gust_fit: Option<GustFit>,
}

/// Indices of the modes a scenario keeps.
pub fn select_modes(case: &Case, scenario: Scenario, sel: &ElasticSelection) -> Result<Vec<usize>, PipelineError> {
    let case_err = |m: String| PipelineError::Case { case: case.name.clone(), message: m };
    let rigid: Vec<usize> = (0..case.modes.len()).filter(|&i| case.modes[i].kind == ModeKind::Rigid).collect();
    let elastic: Vec<usize> = (0..case.modes.len()).filter(|&i| case.modes[i].kind == ModeKind::Elastic).collect();
    let mut idx = rigid;
    if scenario.has_elastic() {
        match sel {
            ElasticSelection::All => idx.extend(&elastic),
            ElasticSelection::FirstN(n) => {
                if *n > elastic.len() {
                    return Err(case_err(format!("--elastic {n}: the case has only {} elastic modes", elastic.len())));
                }
                idx.extend(&elastic[..*n]);
            }
            ElasticSelection::Names(names) => {
                for nm in names {
                    let i = elastic.iter().copied().find(|&i| case.modes[i].name == *nm).ok_or_else(|| {
                        case_err(format!(
                            "--elastic: no elastic mode named '{nm}' (elastic modes: {})",
                            elastic.iter().map(|&i| case.modes[i].name.as_str()).collect::<Vec<_>>().join(", ")
                        ))
                    })?;
                    if !idx.contains(&i) {
                        idx.push(i);
                    }
                }
                idx.sort_unstable();
            }
        }
    }
    if idx.is_empty() {
        let hint = if scenario.has_elastic() {
            " and no elastic mode was selected (select at least one with --elastic)"
        } else {
            " (use --scenario aeroelastic or quasi-steady-aeroelastic)"
        };
        return Err(case_err(format!(
            "scenario '{}' selects no modes: the case has no rigid-body modes{hint}",
            scenario.name()
        )));
    }
    Ok(idx)
}

/// Reduce structure and table to the selected modes (controls and gust columns kept; M_c gets a
/// zero column per gust axis, sensor shapes the selected columns).
fn reduce(s: &Structure, t: &GafTable, idx: &[usize], n_all: usize, ng: usize) -> (Structure, GafTable) {
    let n = idx.len();
    let nc = s.m_c.ncols();
    let pick = |m: &DMatrix<f64>| DMatrix::from_fn(n, n, |i, j| m[(idx[i], idx[j])]);
    let st = Structure {
        m: pick(&s.m),
        c: pick(&s.c),
        k: pick(&s.k),
        m_c: DMatrix::from_fn(n, nc + ng, |i, j| if j < nc { s.m_c[(idx[i], j)] } else { 0.0 }),
        sensors: s
            .sensors
            .iter()
            .map(|x| super::SensorShape {
                name: x.name.clone(),
                phs: DMatrix::from_fn(6, n, |i, j| x.phs[(i, idx[j])]),
            })
            .collect(),
    };
    let cols: Vec<usize> = idx.iter().copied().chain(n_all..n_all + nc + ng).collect();
    let q = t.q.iter().map(|q| DMatrix::from_fn(n, cols.len(), |i, j| q[(idx[i], cols[j])])).collect();
    (st, GafTable { k: t.k.clone(), q })
}

/// Split a fitted RFA over [modes | controls | gust axes] columns into [`AeroMatrices`].
pub fn split_rfa(rfa: &Rfa, n: usize, gusts: &[crate::model::GustAxis]) -> AeroMatrices {
    let nc = rfa.a0.ncols() - n;
    let na = rfa.r.len();
    AeroMatrices {
        gusts: gusts.to_vec(),
        a0: rfa.a0.columns(0, n).into_owned(),
        a1: rfa.a1.columns(0, n).into_owned(),
        a2: rfa.a2.columns(0, n).into_owned(),
        a0c: rfa.a0.columns(n, nc).into_owned(),
        a1c: rfa.a1.columns(n, nc).into_owned(),
        a2c: rfa.a2.columns(n, nc).into_owned(),
        d: rfa.d.clone(),
        r: rfa.r.clone(),
        e_s: rfa.e.columns(0, n).into_owned(),
        e_c: if na > 0 { rfa.e.columns(n, nc).into_owned() } else { DMatrix::zeros(0, nc) },
    }
}

/// Double matching: add to the rigid-row entries (rigid and control columns) of the
/// table, at every k, the difference between the derivative model's quasi-steady
/// A0_R + ik A1_R − k² A2_R and the panel data's own low-k model Q(0) + ik·Im Q(ik₁)/k₁.
/// Returns the largest |ΔQ|. Afterwards the RFA's A0 and low-k slope of the rigid rows are the
/// derivatives' (the fit is constrained to Q(0) and sees the derivatives' slope in the data),
/// so the substituted derivatives and the fitted lags agree instead of fighting at low k.
fn double_match(t: &mut GafTable, rigid: &derivatives::RigidAero, n: usize) -> f64 {
    let nc = rigid.a0c.ncols();
    let q0 = rfa::extrapolate_q0(t);
    let (k1, q1) =
        t.k.iter().zip(&t.q).find(|(k, _)| **k > 0.0).map(|(k, q)| (*k, q.clone())).expect("validated: a k > 0");
    let mut max = 0.0f64;
    let cols: Vec<(usize, usize)> = (0..6).map(|j| (j, j)).chain((0..nc).map(|j| (n + j, j))).collect();
    for (kk, q) in t.k.iter().zip(t.q.iter_mut()) {
        let k = *kk;
        for i in 0..6 {
            for &(col, jr) in &cols {
                let (a0, a1, a2) = if col < n {
                    (rigid.a0[(i, jr)], rigid.a1[(i, jr)], rigid.a2[(i, jr)])
                } else {
                    (rigid.a0c[(i, jr)], rigid.a1c[(i, jr)], rigid.a2c[(i, jr)])
                };
                let deriv = Complex::new(a0 - k * k * a2, k * a1);
                let panel = Complex::new(q0[(i, col)], k * q1[(i, col)].im / k1);
                let dq = deriv - panel;
                max = max.max(dq.norm());
                q[(i, col)] += dq;
            }
        }
    }
    max
}

/// The speed-independent part of an assembly: modes, structure, and the fitted (and, with
/// derivatives, double-matched) RFA split into [`AeroMatrices`], before derivative
/// substitution. Derivative substitution depends on the flight condition (V, q, trim), so
/// sweeps call [`finish`] once per point on the same `Prepared`.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub scenario: Scenario,
    pub mode_idx: Vec<usize>,
    pub structure: Structure,
    pub aero_fit: AeroMatrices,
    pub rfa: Rfa,
    pub report: FitReport,
    /// The table the RFA was fitted to (selected modes; double-matched when applicable).
    pub table: GafTable,
    pub double_matching_max_correction: Option<f64>,
    pub enforce_invariance: bool,
    pub physics: Option<PhysicsFitReport>,
    /// The gust columns' fit (D and R of the main fit held, see [`rfa::fit_added_columns`]).
    pub gust_fit: Option<GustFit>,
}

/// How well the gust columns were fitted.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GustFit {
    pub axes: Vec<String>,
    /// Max over fitted k of ‖Q_fit − Q‖_F / ‖Q‖_F over the gust columns.
    pub max_k_error: f64,
    /// (k, error) at every fitted k.
    pub k_error: Vec<(f64, f64)>,
}

/// Select modes, double-match, fit.
pub fn prepare(case: &Case, mats: &CaseMatrices, opts: &AssemblyOptions) -> Result<Prepared, PipelineError> {
    let mt = mats.aero.get(opts.mach_set).ok_or_else(|| PipelineError::Case {
        case: case.name.clone(),
        message: format!("Mach set {} does not exist ({} sets)", opts.mach_set, mats.aero.len()),
    })?;
    let idx = select_modes(case, opts.scenario, &opts.elastic)?;
    let n_all = case.modes.len();
    let ng = mats.gusts.len();
    let (st, mut table) = reduce(&mats.structure, &mt.table, &idx, n_all, ng);
    let n = idx.len();
    let mut dm = None;
    let rigid = rigid_aero_for(case, case.derivatives.as_ref(), &idx, &case.flight, &mats.gusts);
    if let (Some(r), true) = (&rigid, opts.double_matching) {
        dm = Some(double_match(&mut table, r, n));
    }
    let n_rigid = idx.iter().filter(|&&i| case.modes[i].kind == ModeKind::Rigid).count();
    // The structural and control columns are fitted first; the gust columns after, on the
    // lag states that fit chose.
    let main_table = if ng == 0 {
        table.clone()
    } else {
        let w = table.n_cols() - ng;
        GafTable { k: table.k.clone(), q: table.q.iter().map(|q| q.columns(0, w).into_owned()).collect() }
    };
    let mut fit_opts = opts.fit.clone();
    // The slope constraint keeps rigid-body roots physical when the rigid rows come from the
    // panel data (bah_plane). With derivatives the rigid rows' A0/A1 are replaced after the fit
    // (and offset by the lags' slope), so constraining them would only cost fit quality.
    if opts.slope_rigid_rows && rigid.is_none() && fit_opts.slope_rows == SlopeConstraint::None && n_rigid > 0 {
        fit_opts.slope_rows = SlopeConstraint::Rows((0..n_rigid).collect());
    }
    let fit_err = |err| PipelineError::Fit {
        file: mats.aero_file.clone(),
        what: format!("{} ({} modes, {} controls)", mt.label, n, case.surfaces.len()),
        err,
    };
    let (fitted, report, physics) = match &opts.physics {
        Some(choice) => {
            let v_min = opts.v_min.unwrap_or(case.flight.v);
            let needs = FitNeeds {
                omega_max_rad_s: omega_max(
                    &st,
                    &main_table,
                    case.reference.b_semichord,
                    case.flight.rho,
                    v_min,
                    opts.actuator_bandwidth_rad_s,
                ),
                v_min,
                b: case.reference.b_semichord,
                v_max: Some(opts.v_max.unwrap_or(v_min).max(v_min)),
                rho: Some(case.flight.rho),
                m_diag: st.m.diagonal().iter().copied().collect(),
                c_diag: st.c.diagonal().iter().copied().collect(),
                k_diag: st.k.diagonal().iter().copied().collect(),
            };
            let (rfa, rep, phys) =
                rfa::policy::fit_physics(&main_table, &fit_opts, &needs, choice, !opts.scenario.has_lags())
                    .map_err(fit_err)?;
            (rfa, rep, Some(phys))
        }
        None => {
            if !opts.scenario.has_lags() {
                // The explicit-options path: a lag-free least-squares fit A0 + A1 p + A2 p²
                // over the tabulated k as given.
                fit_opts.method = rfa::FitMethod::Roger;
                fit_opts.lags = rfa::LagRule::List(Vec::new());
            }
            let (rfa, rep) = rfa::fit(&main_table, &fit_opts).map_err(fit_err)?;
            (rfa, rep, None)
        }
    };
    // The gust columns: fitted after the others with their lag states held (no new states,
    // A2 = 0), on the same k and weights.
    let mut gust_fit = None;
    let mut fitted = fitted;
    if ng > 0 {
        let ncols = main_table.n_cols();
        let gust_table =
            GafTable { k: table.k.clone(), q: table.q.iter().map(|q| q.columns(ncols, ng).into_owned()).collect() };
        let weights = physics.as_ref().map(|p| p.weights.clone()).or_else(|| fit_opts.weights.clone());
        let added = rfa::fit_added_columns(&fitted, &gust_table, weights.as_deref()).map_err(|err| {
            PipelineError::Fit { file: mats.aero_file.clone(), what: format!("{} gust columns", mt.label), err }
        })?;
        gust_fit = Some(GustFit {
            axes: mats.gusts.iter().map(|g| g.name().to_string()).collect(),
            max_k_error: added.max_k_error,
            k_error: table.k.iter().zip(&added.k_error).filter(|(_, e)| e.is_finite()).map(|(k, e)| (*k, *e)).collect(),
        });
        fitted = fitted.with_added_columns(&added);
    }
    let aero_fit = split_rfa(&fitted, n, &mats.gusts);
    Ok(Prepared {
        gust_fit,
        scenario: opts.scenario,
        mode_idx: idx,
        structure: st,
        aero_fit,
        rfa: fitted,
        report,
        table,
        double_matching_max_correction: dm,
        enforce_invariance: opts.enforce_invariance,
        physics,
    })
}

/// The fitted aerodynamics of another Mach table of the case on the lag states of `prep`'s fit
/// (see [`crate::rfa::mach`]): the table reduced to the same modes and double-matched the same
/// way, its structural and control columns fitted with D and R held (A2 when the primary fit
/// has it), its gust columns added as in [`prepare`]. The per-k weights of the primary fit are
/// used when the tables share their k list, unit weights otherwise. Returns the matrices and
/// the held-lag fit error.
pub fn fit_other_mach(
    case: &Case,
    mats: &CaseMatrices,
    prep: &Prepared,
    set: usize,
) -> Result<(AeroMatrices, f64), PipelineError> {
    let mt = mats.aero.get(set).ok_or_else(|| PipelineError::Case {
        case: case.name.clone(),
        message: format!("Mach set {set} does not exist ({} sets)", mats.aero.len()),
    })?;
    let idx = &prep.mode_idx;
    let n = idx.len();
    let ng = mats.gusts.len();
    let (_, mut table) = reduce(&mats.structure, &mt.table, idx, case.modes.len(), ng);
    if prep.double_matching_max_correction.is_some() {
        if let Some(r) = rigid_aero_for(case, case.derivatives.as_ref(), idx, &case.flight, &mats.gusts) {
            double_match(&mut table, &r, n);
        }
    }
    let w = table.n_cols() - ng;
    let cols = |t: &GafTable, from: usize, count: usize| GafTable {
        k: t.k.clone(),
        q: t.q.iter().map(|q| q.columns(from, count).into_owned()).collect(),
    };
    let main_table = cols(&table, 0, w);
    let weights: Option<Vec<f64>> = prep
        .physics
        .as_ref()
        .map(|p| p.weights.clone())
        .filter(|wts| table.k == prep.table.k && wts.len() == table.k.len());
    let fit_err = |err| PipelineError::Fit {
        file: mats.aero_file.clone(),
        what: format!("{} on the lag states of {}", mt.label, mats.aero[0].label),
        err,
    };
    let r = &prep.rfa;
    let primary_main = Rfa {
        a0: r.a0.columns(0, w).into_owned(),
        a1: r.a1.columns(0, w).into_owned(),
        a2: r.a2.columns(0, w).into_owned(),
        d: r.d.clone(),
        r: r.r.clone(),
        e: r.e.columns(0, w).into_owned(),
        method: r.method.clone(),
    };
    let fit_a2 = primary_main.a2.iter().any(|&x| x != 0.0);
    let (mut fitted, held) =
        rfa::mach::fit_at_held_lags(&primary_main, &main_table, weights.as_deref(), fit_a2).map_err(fit_err)?;
    if ng > 0 {
        let added = rfa::fit_added_columns(&fitted, &cols(&table, w, ng), weights.as_deref()).map_err(fit_err)?;
        fitted = fitted.with_added_columns(&added);
    }
    Ok((split_rfa(&fitted, n, &mats.gusts), held.max_k_error))
}

/// Highest frequency of the retained dynamics for the fit range, rad/s: the largest |λ| of
/// the in-vacuo modes (eig M⁻¹K) and of the quasi-steady aeroelastic system at V_min
/// ([M s² + (C − q (b/V) A1) s + K − q A0] ξ = 0 with A0 = Q(0), A1 = the table's slope
/// Im Q(ik₁)/k₁: it gives rigid-body pitch its short-period frequency and roll its subsidence
/// rate), and the actuator bandwidth. 0 when nothing has a frequency (the fit then takes the
/// whole table).
pub fn omega_max(st: &Structure, table: &GafTable, b: f64, rho: f64, v_min: f64, actuator: Option<f64>) -> f64 {
    let n = st.m.nrows();
    let Some(minv) = st.m.clone().try_inverse() else { return 0.0 };
    let q = 0.5 * rho * v_min * v_min;
    let a0 = rfa::extrapolate_q0(table).columns(0, n).into_owned();
    let a1 = match table.k.iter().position(|&k| k > 0.0) {
        Some(i) => table.q[i].columns(0, n).map(|z| z.im / table.k[i]),
        None => DMatrix::zeros(n, n),
    };
    let mut w = actuator.filter(|x| x.is_finite() && *x > 0.0).unwrap_or(0.0);
    let mut consider = |a: DMatrix<f64>, sqrt: bool| {
        for z in a.complex_eigenvalues().iter() {
            let r = if sqrt { z.norm().sqrt() } else { z.norm() };
            if r.is_finite() {
                w = w.max(r);
            }
        }
    };
    consider(&minv * &st.k, true);
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n)).fill_with_identity();
    a.view_mut((n, 0), (n, n)).copy_from(&(-(&minv * (&st.k - a0 * q))));
    a.view_mut((n, n), (n, n)).copy_from(&(-(&minv * (&st.c - a1 * (q * b / v_min)))));
    consider(a, false);
    w
}

/// Derivative-based rigid partitions at a flight condition, when the case has derivatives and
/// the selection starts with the six unit rigid modes. `d` are the derivatives at that
/// condition's trim (the case's own at its own condition, see [`crate::unified::trim`]).
fn rigid_aero_for(
    case: &Case,
    d: Option<&crate::model::Derivatives>,
    idx: &[usize],
    fc: &crate::model::FlightCondition,
    gusts: &[crate::model::GustAxis],
) -> Option<derivatives::RigidAero> {
    let unit_rigid = case.selects_unit_rigid(idx);
    match (d, &case.mass, unit_rigid) {
        (Some(d), Some(m), true) => {
            Some(derivatives::rigid_aero(d, fc, &case.reference, m).with_gusts(d, fc, &case.reference, gusts))
        }
        _ => None,
    }
}

/// The speed-independent ingredients [`finish_parts`] assembles from.
#[derive(Debug, Clone, Copy)]
pub struct Parts<'a> {
    pub scenario: Scenario,
    pub mode_idx: &'a [usize],
    pub structure: &'a Structure,
    /// The fitted aerodynamics before derivative substitution.
    pub aero_fit: &'a AeroMatrices,
    pub enforce_invariance: bool,
}

/// What [`finish_parts`] assembled: the model, the aerodynamics it used (with the engine's
/// channel, when the case has one: [`super::thrust::with_engine`]), the structure over the
/// model's channels when the engine added one (otherwise the parts' own), and the invariance
/// correction.
pub struct Finished {
    pub assembled: super::Assembled,
    pub aero: AeroMatrices,
    pub engine_structure: Option<Structure>,
    pub invariance: Option<f64>,
}

/// Substitute the derivatives `d` (at the trim of `fc`) into `parts.aero_fit` and assemble at
/// `fc`: the one assembly every flight condition goes through (the case's own, a sweep point,
/// `--at`, a plant moving through its envelope).
pub fn finish_parts(
    case: &Case,
    parts: Parts<'_>,
    fc: &crate::model::FlightCondition,
    d: Option<&crate::model::Derivatives>,
) -> Result<Finished, PipelineError> {
    let mut aero = parts.aero_fit.clone();
    let mut invariance = None;
    if let Some(r) = rigid_aero_for(case, d, parts.mode_idx, fc, &parts.aero_fit.gusts) {
        aero.substitute_rigid(&r);
        if parts.enforce_invariance {
            invariance =
                Some(aero.enforce_rigid_invariance(fc.theta0_rad, fc.gamma0_rad(), case.reference.b_semichord));
        }
    }
    let (assembled, engine_structure) =
        match super::thrust::with_engine(case, fc.q(), parts.mode_idx, parts.structure, &aero) {
            Some((structure, with_engine)) => {
                aero = with_engine;
                let assembled = super::build_at(case, fc, d, parts.scenario, parts.mode_idx, &structure, &aero)?;
                (assembled, Some(structure))
            }
            None => (super::build_at(case, fc, d, parts.scenario, parts.mode_idx, parts.structure, &aero)?, None),
        };
    Ok(Finished { assembled, aero, engine_structure, invariance })
}

impl Prepared {
    pub fn parts(&self) -> Parts<'_> {
        Parts {
            scenario: self.scenario,
            mode_idx: &self.mode_idx,
            structure: &self.structure,
            aero_fit: &self.aero_fit,
            enforce_invariance: self.enforce_invariance,
        }
    }
}

/// Substitute the case's derivatives at flight condition `fc` (V, ρ, trim) and assemble.
pub fn finish(
    case: &Case,
    prep: &Prepared,
    fc: &crate::model::FlightCondition,
) -> Result<AssemblyResult, PipelineError> {
    finish_with(case, prep, fc, case.derivatives.as_ref())
}

/// [`finish`] with the derivatives at `fc`'s trim.
pub fn finish_with(
    case: &Case,
    prep: &Prepared,
    fc: &crate::model::FlightCondition,
    d: Option<&crate::model::Derivatives>,
) -> Result<AssemblyResult, PipelineError> {
    let Finished { assembled, aero, engine_structure, invariance } = finish_parts(case, prep.parts(), fc, d)?;
    let structure = engine_structure.unwrap_or_else(|| prep.structure.clone());
    Ok(AssemblyResult {
        assembled,
        mode_idx: prep.mode_idx.clone(),
        structure,
        aero,
        rfa: Some(prep.rfa.clone()),
        report: Some(prep.report.clone()),
        double_matching_max_correction: prep.double_matching_max_correction,
        invariance_max_correction: invariance,
        physics: prep.physics.clone(),
        gust_fit: prep.gust_fit.clone(),
    })
}

/// Assemble a scenario of Table 1 for a case with matrices, at the case's flight condition.
pub fn assemble_case(
    case: &Case,
    mats: &CaseMatrices,
    opts: &AssemblyOptions,
) -> Result<AssemblyResult, PipelineError> {
    let prep = prepare(case, mats, opts)?;
    finish(case, &prep, &case.flight)
}

/// Frequency-domain transfer ξ(s)/δ(s) of the modal equation with the fitted Q (the
/// transfer-function identity: it must equal [`state_space_transfer`] of the assembled model):
/// [M s² + C s + K − q Q_s(p)] ξ = [q Q_c(p) − M_c s²] δ, p = s b / V.
pub fn direct_transfer(
    s: &Structure,
    aero: &AeroMatrices,
    q: f64,
    v: f64,
    b: f64,
    sv: Complex<f64>,
) -> Option<DMatrix<Complex<f64>>> {
    let n = s.m.nrows();
    let nc = s.m_c.ncols();
    let p = sv * (b / v);
    let c = |m: &DMatrix<f64>| m.map(|x| Complex::new(x, 0.0));
    let na = aero.n_lag();
    // lag operator L(p) = D (pI − R)⁻¹ (applied to E p)
    let mut lag_s = DMatrix::<Complex<f64>>::zeros(n, n);
    let mut lag_c = DMatrix::<Complex<f64>>::zeros(n, nc);
    for a in 0..na {
        let f = p / (p - Complex::new(aero.r[a], 0.0));
        for i in 0..n {
            let di = aero.d[(i, a)];
            for j in 0..n {
                lag_s[(i, j)] += f * di * aero.e_s[(a, j)];
            }
            for j in 0..nc {
                lag_c[(i, j)] += f * di * aero.e_c[(a, j)];
            }
        }
    }
    let qs = c(&aero.a0) + c(&aero.a1) * p + c(&aero.a2) * (p * p) + lag_s;
    let qc = c(&aero.a0c) + c(&aero.a1c) * p + c(&aero.a2c) * (p * p) + lag_c;
    let lhs = c(&s.m) * (sv * sv) + c(&s.c) * sv + c(&s.k) - qs * Complex::new(q, 0.0);
    let rhs = qc * Complex::new(q, 0.0) - c(&s.m_c) * (sv * sv);
    lhs.lu().solve(&rhs)
}

/// State-space transfer from δ to ξ: (sI − A)⁻¹ (B_δ + s B_δ̇ + s² B_δ̈), rows of ξ.
pub fn state_space_transfer(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    n_modes: usize,
    nc: usize,
    sv: Complex<f64>,
) -> Option<DMatrix<Complex<f64>>> {
    let ns = a.nrows();
    let lhs = DMatrix::<Complex<f64>>::from_fn(ns, ns, |i, j| {
        let d = if i == j { sv } else { Complex::new(0.0, 0.0) };
        d - Complex::new(a[(i, j)], 0.0)
    });
    let rhs = DMatrix::<Complex<f64>>::from_fn(ns, nc, |i, j| {
        Complex::new(b[(i, j)], 0.0) + sv * b[(i, nc + j)] + sv * sv * b[(i, 2 * nc + j)]
    });
    let x = lhs.lu().solve(&rhs)?;
    Some(x.rows(0, n_modes).into_owned())
}

/// Lag roots actually used, (V/b)·r, for display.
pub fn lag_poles(aero: &AeroMatrices, v: f64, b: f64) -> DVector<f64> {
    aero.r.map(|r| r * v / b)
}
