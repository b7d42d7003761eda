//! Rational function approximation (RFA) of tabulated generalized aerodynamic forces.
//!
//! This module owns the step "tabulated Q(ik) → Laplace-domain Q(p)" of the unified
//! formulation (Baldelli, Chen & Panza, J. Aircraft 43(3), 2006): the table type
//! [`GafTable`], the fit ([`fit`]), the fitted model ([`Rfa`]) and its quality report
//! ([`FitReport`]). It knows nothing about structures, axes or derivatives; derivative
//! substitution into A0/A1/A2 happens downstream on the returned matrices.
//!
//! # Model (the paper's Eq. 3)
//!
//! ```text
//! Q(p) = A0 + A1 p + A2 p² + D (p I − R)⁻¹ E p,     R = diag(−γ_a), γ_a > 0,
//! ```
//!
//! with the nondimensional Laplace variable p = s b / V (b = semichord), fitted to data at
//! p = ik, k ≥ 0 real. At p = ik the lag term of root γ is ik/(ik + γ), so
//!
//! ```text
//! Re Q(ik) = A0 − k² A2 + Σ_a k²/(k² + γ_a²) D(:,a) E(a,:)
//! Im Q(ik) = k A1       + Σ_a k γ_a/(k² + γ_a²) D(:,a) E(a,:)
//! ```
//!
//! Two fits are implemented:
//!
//! * **Roger** (Roger 1977; Tiffany & Adams, NASA TP-2776): each element is fitted
//!   independently by linear least squares with one lag matrix A_{2+l} per root γ_l. In the
//!   D(pI−R)⁻¹E form (as the paper's Eq. 3 needs it) this is n_a = n_lags·n_cols lag states:
//!   R = −γ_l repeated n_cols times (lag-major), E = stacked identities, D = [A_3 … A_{2+n}].
//! * **Minimum-state** (Karpel 1981/1990): D (n_rows×n_a) and E (n_a×n_cols) full, n_a ≪
//!   n_lags·n_cols, γ fixed. Alternating linear least squares: (a) D fixed, solve every column
//!   j for its free A-terms and E(:,j); (b) E fixed, solve every row i for its free A-terms and
//!   D(i,:). Each half step is an exact minimisation over its block, so the total (weighted,
//!   normalised) error never increases; the history is reported. Started from a Roger-derived
//!   D ([`MinStateStart`]), accelerated by a monotone line search; see `minstate.rs`.
//! * Optional **lag-root optimisation** ([`fit_optimised_lags`]): Nelder–Mead on ln γ around
//!   either fit (variable projection), see `lagopt.rs`.
//! * The **default fit** ([`policy::fit_physics`]): range, per-k weights and lag roots chosen
//!   from the retained dynamics and the speeds of use, see `policy.rs`.
//! * **Added columns** ([`fit_added_columns`], the gust columns): D and R of a fitted RFA held,
//!   A1 and E of the new columns by linear least squares, A2 = 0, no new lag states; see
//!   `added.rs`.
//!
//! # Constraints and weighting
//!
//! * **A0 = Q(0) exactly**: it is never fitted. If the table contains k = 0, A0 is a bit-for-bit
//!   copy of Re Q(0); otherwise it is extrapolated by [`extrapolate_q0`] (a polynomial in k²
//!   through the three smallest k, because Re Q(ik) is even in k). The lag terms vanish at p = 0,
//!   so Q_fit(0) = A0.
//! * **Slope constraint** ([`SlopeConstraint`]): selected rows have the model's *total*
//!   low-frequency slope fixed, A1 + Σ_a D(:,a)E(a,:)/γ_a = Im Q(ik₁)/k₁ at the smallest
//!   tabulated k > 0 (A1 is recovered from the lag terms), so that Q_fit(ik) equals
//!   Q(0) + ik·Im Q(ik₁)/k₁ to first order in k whatever the lags do. (Fixing A1 alone, as an earlier version did, leaves the lags
//!   free to change the slope: with weights that favour low k this gave wrong rigid-body
//!   damping.) The lag design of such a row changes accordingly, see `Prep::lag_basis_for`.
//! * **A2** optional (`use_a2 = false` → A2 = 0).
//! * **Normalisation** by N_ij = max_k |Q_ij(ik)| (floored, see [`FitOptions::zero_floor`], so
//!   that round-off entries of physically zero couplings do not get the weight of real data).
//!   Elements in an all-zero row or column get weight 0. Never 1/k weighting.
//! * **Per-k weights** multiply the residuals of that k (objective Σ w_k² |r|²).
//! * **Stable lags**: every γ must be finite and > 0; duplicates are rejected.
//!
//! Linear least squares use faer's Householder QR with `Par::Seq` (column-equilibrated, with an
//! SVD fallback when numerically rank deficient), see `lsq.rs`. The many tiny systems of the
//! minimum-state inner loop use the same algorithm written out on slices (faer's generic code is
//! monomorphised in this crate, ~2 ms per 170×8 solve at the dev profile's opt-level 0).
//!
//! Indices in error messages and reports are 0-based for k, rows and columns; lag roots are
//! named γ_1 … γ_n (1-based, as in the literature).

mod added;
mod lagopt;
mod lsq;
pub mod mach;
mod minstate;
pub mod policy;
mod report;
mod roger;
mod table;

pub use added::{fit_added_columns, AddedColumns};
pub use lagopt::{fit_optimised_lags, LagOptimisation, LagOptimisationReport};
pub use report::{argand_series, k_error_interpolated, ArgandSeries, FitReport, WorstEntry};
pub use table::extrapolate_q0;

use nalgebra::{Complex, DMatrix, DVector};

/// Tabulated generalized aerodynamic forces Q(ik): one `n_rows × n_cols` complex matrix per
/// reduced frequency k (k = ω b / V, b = semichord). Columns are the structural modes followed by
/// the control surfaces (build it with [`GafTable::hstack`] from Q_hh and Q_hc).
#[derive(Debug, Clone, PartialEq)]
pub struct GafTable {
    /// Reduced frequencies, strictly increasing, ≥ 0.
    pub k: Vec<f64>,
    /// Q(ik) for each k, all of the same size.
    pub q: Vec<DMatrix<Complex<f64>>>,
}

/// How the lag roots γ are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum LagRule {
    /// Roger's rule γ_l = k_max / l, l = 1..n.
    Roger { n: usize },
    /// ZAERO's default γ_l = 1.7 k_max (l/(n+1))², l = 1..n.
    Zaero { n: usize },
    /// Explicit list (all must be finite, > 0 and distinct).
    List(Vec<f64>),
}

/// The fitting algorithm.
#[derive(Debug, Clone, PartialEq)]
pub enum FitMethod {
    /// Roger: one lag matrix per root, elements fitted independently.
    Roger,
    /// Karpel's minimum-state: `n_states` lag states (the lag rule must give exactly
    /// `n_states` roots), alternating least squares for at most `max_iter` iterations, stopping
    /// when the relative improvement of the total error falls below `tol`.
    MinimumState { n_states: usize, max_iter: usize, tol: f64 },
}

/// Which rows have their total low-frequency slope A1 + Σ D E/γ fixed to Im Q(ik)/k at the
/// smallest tabulated k > 0.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum SlopeConstraint {
    /// A1 fitted everywhere.
    #[default]
    None,
    /// Every row fixed.
    All,
    /// Only these rows (0-based) fixed.
    Rows(Vec<usize>),
}

/// Options of [`fit`]. `FitOptions::default()` is a Roger fit with the ZAERO rule and 4 lags,
/// A2 on, no slope constraint, normalised, unit weights.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    pub method: FitMethod,
    pub lags: LagRule,
    /// Fit A2 (otherwise A2 = 0).
    pub use_a2: bool,
    pub slope_rows: SlopeConstraint,
    /// Weight each element's residual by 1/N_ij, N_ij = max_k |Q_ij(ik)| (floored). Only the
    /// minimum-state fit depends on it (Roger elements are independent); the report always
    /// uses normalised errors.
    pub normalise: bool,
    /// Optional weight per tabulated k (finite, ≥ 0), multiplying that k's residuals.
    pub weights: Option<Vec<f64>>,
    /// Optional weight per element (n_rows × n_cols, finite, ≥ 0) that replaces the
    /// normalisation 1/N_ij (elements of all-zero rows or columns stay at weight 0). Roger
    /// elements are independent, so it matters only for minimum-state and the lag search.
    pub element_weights: Option<DMatrix<f64>>,
    /// Optional weight per (k, element): one n_rows × n_cols matrix (finite, ≥ 0) per tabulated
    /// k, multiplying that residual on top of the per-k weight and replacing the element
    /// normalisation (the physical weights of [`policy`]). Roger only: each element is then
    /// solved with its own weighted design; minimum-state refuses it.
    pub point_weights: Option<Vec<DMatrix<f64>>>,
    /// Normaliser floor, relative: N_ij = max(max_k |Q_ij|, zero_floor·sqrt(R_i C_j),
    /// 1e-4·zero_floor·Q_max), where R_i and C_j are the largest |Q| in row i and column j and
    /// Q_max the largest in the table. The first floor keeps round-off entries next to real data
    /// (e.g. symmetric/antisymmetric cross terms) from being weighted like real data; the second
    /// catches rows or columns that are round-off throughout (modes without aerodynamic coupling,
    /// e.g. BAH modes 5 and 10). Default 1e-6; 0 disables both (then only elements of exactly zero
    /// rows or columns are skipped).
    pub zero_floor: f64,
    /// If set, warn when the table's k_max is below this value (ω_max b / V_min).
    pub k_max_required: Option<f64>,
    /// Starting guess of the minimum-state iteration (ignored by Roger).
    pub min_state_start: MinStateStart,
}

/// Starting D of the minimum-state iteration.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum MinStateStart {
    /// Weighted rank-1 approximation of each lag matrix of a Roger fit with the same roots.
    #[default]
    Roger,
    /// D(i mod n_rows, i mod n_a) = 1 for i < max(n_rows, n_a), else 0 (no zero row or column).
    IdentityLike,
    /// A given n_rows × n_states D (e.g. the result at a neighbouring Mach number).
    D(DMatrix<f64>),
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            method: FitMethod::Roger,
            lags: LagRule::Zaero { n: 4 },
            use_a2: true,
            slope_rows: SlopeConstraint::None,
            normalise: true,
            weights: None,
            element_weights: None,
            point_weights: None,
            zero_floor: 1e-6,
            k_max_required: None,
            min_state_start: MinStateStart::Roger,
        }
    }
}

impl FitOptions {
    /// Roger fit with the given lag rule, other options default.
    pub fn roger(lags: LagRule) -> Self {
        FitOptions { lags, ..Default::default() }
    }

    /// Minimum-state fit with `n_states` ZAERO-rule roots, at most 1000 iterations, tol 1e-6
    /// (on the male-uav data with 8 states this stops after ~330 iterations, within 0.01 % of
    /// the error reached after 1500).
    pub fn minimum_state(n_states: usize) -> Self {
        FitOptions {
            method: FitMethod::MinimumState { n_states, max_iter: 1000, tol: 1e-6 },
            lags: LagRule::Zaero { n: n_states },
            ..Default::default()
        }
    }
}

/// A fitted rational function approximation (the paper's Eq. 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Rfa {
    pub a0: DMatrix<f64>,
    pub a1: DMatrix<f64>,
    pub a2: DMatrix<f64>,
    /// n_rows × n_a.
    pub d: DMatrix<f64>,
    /// The n_a diagonal entries of R (= −γ_a), all < 0.
    pub r: DVector<f64>,
    /// n_a × n_cols.
    pub e: DMatrix<f64>,
    /// "roger" or "minimum-state".
    pub method: String,
}

impl Rfa {
    /// Q(p) = A0 + A1 p + A2 p² + D (pI − R)⁻¹ E p.
    pub fn eval(&self, p: Complex<f64>) -> DMatrix<Complex<f64>> {
        let (m, n) = (self.n_rows(), self.n_cols());
        let na = self.n_lag_states();
        let lag: Vec<Complex<f64>> = (0..na).map(|a| p / (p - self.r[a])).collect();
        let p2 = p * p;
        // The lag states that feed column j (E's nonzeros; a Roger E has one per root in each
        // column). A zero e_aj adds an exact ±0 to the sum, so skipping it leaves every value
        // as the full sum over a gives it, in a fraction of the time.
        let mut feeds: Vec<usize> = Vec::with_capacity(na);
        let mut q = DMatrix::zeros(m, n);
        for j in 0..n {
            feeds.clear();
            feeds.extend((0..na).filter(|&a| self.e[(a, j)] != 0.0));
            for i in 0..m {
                let mut s = Complex::new(self.a0[(i, j)], 0.0) + p * self.a1[(i, j)] + p2 * self.a2[(i, j)];
                for &a in &feeds {
                    s += lag[a] * (self.d[(i, a)] * self.e[(a, j)]);
                }
                q[(i, j)] = s;
            }
        }
        q
    }

    /// Element (i, j) of Q(p).
    pub fn eval_element(&self, p: Complex<f64>, i: usize, j: usize) -> Complex<f64> {
        let mut s = Complex::new(self.a0[(i, j)], 0.0) + p * self.a1[(i, j)] + p * p * self.a2[(i, j)];
        for a in 0..self.n_lag_states() {
            // a zero e_aj adds an exact ±0 (see `eval`)
            if self.e[(a, j)] == 0.0 {
                continue;
            }
            s += p / (p - self.r[a]) * (self.d[(i, a)] * self.e[(a, j)]);
        }
        s
    }

    /// Q(ik).
    pub fn eval_k(&self, k: f64) -> DMatrix<Complex<f64>> {
        self.eval(Complex::new(0.0, k))
    }

    /// Number of aerodynamic lag states n_a (Roger: n_lags·n_cols).
    pub fn n_lag_states(&self) -> usize {
        self.r.len()
    }

    pub fn n_rows(&self) -> usize {
        self.a0.nrows()
    }

    pub fn n_cols(&self) -> usize {
        self.a0.ncols()
    }

    /// Distinct lag roots γ = −r, in order of first appearance.
    pub fn lag_roots(&self) -> Vec<f64> {
        let mut g: Vec<f64> = Vec::new();
        for &r in self.r.iter() {
            if !g.contains(&-r) {
                g.push(-r);
            }
        }
        g
    }
}

/// Errors of the RFA module. Each message names the offending item.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RfaError {
    #[error("table is empty (no k values)")]
    EmptyTable,
    #[error("table has {n_k} k values but {n_q} Q blocks")]
    CountMismatch { n_k: usize, n_q: usize },
    #[error("k[{index}] = {value} is not finite")]
    NonFiniteK { index: usize, value: f64 },
    #[error("k[{index}] = {value} is negative (k must be >= 0)")]
    NegativeK { index: usize, value: f64 },
    #[error("k list not strictly increasing at index {index} (k={value} after k={prev})")]
    NotIncreasing { index: usize, value: f64, prev: f64 },
    #[error("Q blocks are empty ({rows}×{cols})")]
    EmptyMatrix { rows: usize, cols: usize },
    #[error("Q block {index} (k={k}) is {rows}×{cols} but block 0 is {rows0}×{cols0}")]
    InconsistentSize { index: usize, k: f64, rows: usize, cols: usize, rows0: usize, cols0: usize },
    #[error("{what} in Q at k index {k_index} entry ({row},{col})")]
    NonFiniteQ { what: &'static str, k_index: usize, row: usize, col: usize },
    #[error("table has no k > 0 (k = {k:?}): nothing to fit")]
    NoPositiveK { k: Vec<f64> },
    /// Too few equations per element for the unknowns (message says which and how many).
    #[error("{message}")]
    Underdetermined { n_lags: usize, max_unknowns: usize, message: String },
    #[error("lag root γ_{index} = {value} is not positive (unstable lag)")]
    UnstableLag { index: usize, value: f64 },
    #[error("lag root γ_{index} = {value} is not finite")]
    NonFiniteLag { index: usize, value: f64 },
    #[error("lag roots γ_{first} and γ_{second} are equal ({value}): duplicate lag terms")]
    DuplicateLag { first: usize, second: usize, value: f64 },
    #[error("minimum-state fit needs at least one lag state (n_states = 0)")]
    NoStates,
    #[error("minimum-state fit asks for n_states = {n_states} but the lag rule gives {n_roots} roots")]
    LagCountMismatch { n_states: usize, n_roots: usize },
    #[error("slope-constraint row {row} out of range (table has {n_rows} rows)")]
    SlopeRowOutOfRange { row: usize, n_rows: usize },
    #[error("{n_weights} weights given for {n_k} k values")]
    WeightCount { n_weights: usize, n_k: usize },
    #[error("weight w[{index}] = {value} is not a finite non-negative number")]
    BadWeight { index: usize, value: f64 },
    #[error("invalid option {name}: {message}")]
    InvalidOption { name: &'static str, message: String },
    #[error("cannot join tables: {0}")]
    Join(String),
}

/// Fit an RFA to the table. Returns the model and its quality report.
pub fn fit(table: &GafTable, opts: &FitOptions) -> Result<(Rfa, FitReport), RfaError> {
    let prep = table::Prep::new(table, opts)?;
    let (rfa, history, converged, cond) = match &opts.method {
        FitMethod::Roger => {
            let (rfa, cond) = roger::fit(&prep);
            (rfa, Vec::new(), true, cond)
        }
        FitMethod::MinimumState { max_iter, tol, .. } => {
            let out = minstate::fit(&prep, *max_iter, *tol);
            (out.rfa, out.history, out.converged, out.cond)
        }
    };
    let mut warnings = prep.warnings.clone();
    if let FitMethod::MinimumState { max_iter, .. } = &opts.method {
        if !converged {
            warnings.push(format!(
                "minimum-state iteration stopped at max_iter = {max_iter} before the relative \
                 improvement fell below tol"
            ));
        }
    }
    if cond > 1e10 {
        warnings.push(format!(
            "least-squares design is ill-conditioned (condition {cond:.2e}): lag roots too close \
             or too many for the k range; coefficients are poorly determined"
        ));
    }
    let report = report::build(table, &prep, &rfa, history, converged, cond, warnings);
    Ok((rfa, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_element_matches_eval_and_lag_roots_dedup() {
        let rfa = Rfa {
            a0: DMatrix::from_row_slice(1, 2, &[1.0, 2.0]),
            a1: DMatrix::from_row_slice(1, 2, &[0.5, -0.5]),
            a2: DMatrix::from_row_slice(1, 2, &[0.1, 0.2]),
            d: DMatrix::from_row_slice(1, 3, &[1.0, 2.0, 3.0]),
            r: DVector::from_vec(vec![-0.2, -0.2, -0.7]),
            e: DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.5, 0.5]),
            method: "test".into(),
        };
        let p = Complex::new(-0.1, 0.8);
        let q = rfa.eval(p);
        for j in 0..2 {
            assert!((q[(0, j)] - rfa.eval_element(p, 0, j)).norm() < 1e-15);
        }
        // Hand evaluation of element (0,0): 1 + 0.5p + 0.1p² + 1·p/(p+0.2) + 3·0.5·p/(p+0.7).
        let want = 1.0 + 0.5 * p + 0.1 * p * p + p / (p + 0.2) + 1.5 * p / (p + 0.7);
        assert!((q[(0, 0)] - want).norm() < 1e-15);
        assert_eq!(rfa.lag_roots(), vec![0.2, 0.7]);
        assert_eq!(rfa.eval(Complex::new(0.0, 0.0)).map(|z| z.re), rfa.a0);
    }

    #[test]
    fn interpolated_k_error_is_the_report_at_tabulated_k_and_linear_between() {
        // Q(ik) = 1 + ik (a single 1x1 entry, linear in k): a lag-free rfa Q(p) = 1 + p fits it
        // exactly, and the table read linearly in k is exact too; an rfa 1 + 2p is off by k.
        let k = vec![0.0, 0.5, 1.0];
        let q = k.iter().map(|&k| DMatrix::from_element(1, 1, Complex::new(1.0, k))).collect();
        let table = GafTable::new(k, q).unwrap();
        let lin = |a1: f64| Rfa {
            a0: DMatrix::from_element(1, 1, 1.0),
            a1: DMatrix::from_element(1, 1, a1),
            a2: DMatrix::zeros(1, 1),
            d: DMatrix::zeros(1, 0),
            r: DVector::zeros(0),
            e: DMatrix::zeros(0, 1),
            method: "test".into(),
        };
        assert_eq!(k_error_interpolated(&table, &lin(1.0), 0.3), Some(0.0));
        let e = k_error_interpolated(&table, &lin(2.0), 0.3).unwrap();
        let want = 0.3 / (1.0f64 + 0.09).sqrt();
        assert!((e - want).abs() < 1e-15, "{e} vs {want}");
        // At a tabulated k it is the tabulated error; outside the table there is nothing to compare.
        let at = k_error_interpolated(&table, &lin(2.0), 1.0).unwrap();
        assert!((at - 1.0 / 2f64.sqrt()).abs() < 1e-15);
        assert_eq!(k_error_interpolated(&table, &lin(2.0), 1.5), None);
        assert_eq!(k_error_interpolated(&table, &lin(2.0), f64::NAN), None);
    }
}
