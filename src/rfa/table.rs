//! Table validation, Q(0) extrapolation, lag-root rules and the preprocessing shared by both
//! fits (A0, slope-constraint values, normalisers, weights, unknown counting).

use super::{FitMethod, FitOptions, GafTable, LagRule, RfaError, SlopeConstraint};
use nalgebra::{Complex, DMatrix};

impl GafTable {
    /// Build and validate a table.
    pub fn new(k: Vec<f64>, q: Vec<DMatrix<Complex<f64>>>) -> Result<Self, RfaError> {
        let t = GafTable { k, q };
        t.validate()?;
        Ok(t)
    }

    /// Build from row-major real and imaginary parts, one slice of `n_rows·n_cols` values per k.
    pub fn from_row_major(
        k: Vec<f64>,
        n_rows: usize,
        n_cols: usize,
        re: &[Vec<f64>],
        im: &[Vec<f64>],
    ) -> Result<Self, RfaError> {
        if re.len() != k.len() || im.len() != k.len() {
            return Err(RfaError::CountMismatch { n_k: k.len(), n_q: re.len().min(im.len()) });
        }
        let mut q = Vec::with_capacity(k.len());
        for (idx, (r, i)) in re.iter().zip(im).enumerate() {
            if r.len() != n_rows * n_cols || i.len() != n_rows * n_cols {
                return Err(RfaError::InconsistentSize {
                    index: idx,
                    k: k[idx],
                    rows: r.len().min(i.len()) / n_cols.max(1),
                    cols: n_cols,
                    rows0: n_rows,
                    cols0: n_cols,
                });
            }
            q.push(DMatrix::from_fn(n_rows, n_cols, |a, b| Complex::new(r[a * n_cols + b], i[a * n_cols + b])));
        }
        GafTable::new(k, q)
    }

    /// Join two tables with the same k list and row count column-wise: [Q_hh | Q_hc].
    pub fn hstack(a: &GafTable, b: &GafTable) -> Result<GafTable, RfaError> {
        a.validate()?;
        b.validate()?;
        if a.k != b.k {
            return Err(RfaError::Join(format!(
                "k lists differ ({} values {:?} vs {} values {:?})",
                a.k.len(),
                a.k,
                b.k.len(),
                b.k
            )));
        }
        if a.n_rows() != b.n_rows() {
            return Err(RfaError::Join(format!("left table has {} rows, right table {}", a.n_rows(), b.n_rows())));
        }
        let (m, na, nb) = (a.n_rows(), a.n_cols(), b.n_cols());
        let q =
            a.q.iter()
                .zip(&b.q)
                .map(|(x, y)| DMatrix::from_fn(m, na + nb, |i, j| if j < na { x[(i, j)] } else { y[(i, j - na)] }))
                .collect();
        Ok(GafTable { k: a.k.clone(), q })
    }

    /// Rows of Q (0 for an empty table).
    pub fn n_rows(&self) -> usize {
        self.q.first().map_or(0, |m| m.nrows())
    }

    /// Columns of Q (0 for an empty table).
    pub fn n_cols(&self) -> usize {
        self.q.first().map_or(0, |m| m.ncols())
    }

    /// Largest tabulated k.
    pub fn k_max(&self) -> f64 {
        self.k.last().copied().unwrap_or(0.0)
    }

    /// Check counts, k ordering and sign, matrix sizes and finiteness.
    pub fn validate(&self) -> Result<(), RfaError> {
        if self.k.is_empty() {
            return Err(RfaError::EmptyTable);
        }
        if self.k.len() != self.q.len() {
            return Err(RfaError::CountMismatch { n_k: self.k.len(), n_q: self.q.len() });
        }
        for (i, &k) in self.k.iter().enumerate() {
            if !k.is_finite() {
                return Err(RfaError::NonFiniteK { index: i, value: k });
            }
            if k < 0.0 {
                return Err(RfaError::NegativeK { index: i, value: k });
            }
            if i > 0 && k <= self.k[i - 1] {
                return Err(RfaError::NotIncreasing { index: i, value: k, prev: self.k[i - 1] });
            }
        }
        let (m, n) = self.q[0].shape();
        if m == 0 || n == 0 {
            return Err(RfaError::EmptyMatrix { rows: m, cols: n });
        }
        for (idx, q) in self.q.iter().enumerate() {
            if q.shape() != (m, n) {
                return Err(RfaError::InconsistentSize {
                    index: idx,
                    k: self.k[idx],
                    rows: q.nrows(),
                    cols: q.ncols(),
                    rows0: m,
                    cols0: n,
                });
            }
        }
        for (idx, q) in self.q.iter().enumerate() {
            for i in 0..m {
                for j in 0..n {
                    let z = q[(i, j)];
                    if !(z.re.is_finite() && z.im.is_finite()) {
                        let what = if z.re.is_nan() || z.im.is_nan() { "NaN" } else { "infinite value" };
                        return Err(RfaError::NonFiniteQ { what, k_index: idx, row: i, col: j });
                    }
                }
            }
        }
        if self.k.iter().all(|&k| k == 0.0) {
            return Err(RfaError::NoPositiveK { k: self.k.clone() });
        }
        Ok(())
    }
}

impl LagRule {
    /// The lag roots γ for a table whose largest k is `k_max`. Lists are validated (finite,
    /// positive, distinct).
    pub fn roots(&self, k_max: f64) -> Result<Vec<f64>, RfaError> {
        let g: Vec<f64> = match self {
            LagRule::Roger { n } => (1..=*n).map(|l| k_max / l as f64).collect(),
            LagRule::Zaero { n } => {
                let n1 = (*n + 1) as f64;
                (1..=*n).map(|l| 1.7 * k_max * (l as f64 / n1).powi(2)).collect()
            }
            LagRule::List(v) => v.clone(),
        };
        for (i, &v) in g.iter().enumerate() {
            if !v.is_finite() {
                return Err(RfaError::NonFiniteLag { index: i + 1, value: v });
            }
            if v <= 0.0 {
                return Err(RfaError::UnstableLag { index: i + 1, value: v });
            }
        }
        for i in 0..g.len() {
            for j in i + 1..g.len() {
                if g[i] == g[j] {
                    return Err(RfaError::DuplicateLag { first: i + 1, second: j + 1, value: g[i] });
                }
            }
        }
        Ok(g)
    }
}

/// Q(0) as used for A0.
///
/// * If the table contains k = 0: Re Q at k = 0, bit for bit (Im Q(0) is ignored; the fit
///   warns if it is not negligible).
/// * Otherwise: Re Q(ik) is an even function of k for any rational model of the paper's form,
///   so each element of Re Q is interpolated by a polynomial in k² through the (up to) three
///   smallest tabulated k and evaluated at k = 0 (Lagrange form; with one or two k values this
///   is a constant or a straight line in k²).
///
/// # Panics
/// If the table is invalid (see [`GafTable::validate`]); [`fit`](super::fit) checks first and
/// returns the error instead.
pub fn extrapolate_q0(table: &GafTable) -> DMatrix<f64> {
    if let Err(e) = table.validate() {
        panic!("extrapolate_q0: invalid table: {e}");
    }
    q0_of_valid(table).0
}

/// Q(0) and a description of where it came from.
pub(crate) fn q0_of_valid(table: &GafTable) -> (DMatrix<f64>, String) {
    if table.k[0] == 0.0 {
        return (table.q[0].map(|z| z.re), "Re Q at tabulated k = 0".to_string());
    }
    let np = table.k.len().min(3);
    let x: Vec<f64> = table.k[..np].iter().map(|k| k * k).collect();
    let coef: Vec<f64> = (0..np)
        .map(|i| {
            let mut c = 1.0;
            for j in 0..np {
                if j != i {
                    c *= -x[j] / (x[i] - x[j]);
                }
            }
            c
        })
        .collect();
    let (m, n) = table.q[0].shape();
    let q0 = DMatrix::from_fn(m, n, |i, j| (0..np).map(|l| coef[l] * table.q[l][(i, j)].re).sum());
    let ks: Vec<String> = table.k[..np].iter().map(|k| format!("{k}")).collect();
    (q0, format!("extrapolated to k = 0 (polynomial in k² through Re Q at k = {})", ks.join(", ")))
}

/// Everything both fits need, computed once from the table and the options.
pub(crate) struct Prep<'a> {
    pub table: &'a GafTable,
    pub m: usize,
    pub n: usize,
    /// Indices (into the table) of the k > 0 with nonzero weight: the fitted points.
    pub pos: Vec<usize>,
    /// k and weight of each fitted point.
    pub kp: Vec<f64>,
    pub wp: Vec<f64>,
    /// Lag roots γ (> 0).
    pub gamma: Vec<f64>,
    pub use_a2: bool,
    pub a0: DMatrix<f64>,
    pub a0_source: String,
    /// Rows whose A1 is fixed, and the fixed values (zero elsewhere).
    pub a1_fixed: Vec<bool>,
    pub a1_fix: DMatrix<f64>,
    /// The k at which the slope constraint was evaluated (if any row is fixed).
    pub slope_k: Option<f64>,
    /// Element normalisers N_ij (floored; 0 only for elements of an all-zero row or column).
    pub norm: DMatrix<f64>,
    /// Fitting weight of each element: 1/N_ij (or 1 without normalisation), 0 if skipped.
    pub fitw: DMatrix<f64>,
    /// Per fitted point (index into `pos`), per element weight (replaces `fitw` where set).
    pub pointw: Option<Vec<DMatrix<f64>>>,
    pub warnings: Vec<String>,
    /// How many of `warnings` do not depend on the lag roots (the rest are [`lag_warnings`]).
    base_warnings: usize,
    pub start: super::MinStateStart,
}

/// The lag roots of `opts` and the minimum-state checks that depend on them.
fn lag_roots(opts: &FitOptions, m: usize, k_max: f64) -> Result<Vec<f64>, RfaError> {
    let gamma = opts.lags.roots(k_max)?;
    if let FitMethod::MinimumState { n_states, max_iter, tol } = &opts.method {
        if *n_states == 0 {
            return Err(RfaError::NoStates);
        }
        if gamma.len() != *n_states {
            return Err(RfaError::LagCountMismatch { n_states: *n_states, n_roots: gamma.len() });
        }
        if *max_iter == 0 {
            return Err(RfaError::InvalidOption {
                name: "max_iter",
                message: "0 (minimum-state needs at least one iteration)".into(),
            });
        }
        if let super::MinStateStart::D(d0) = &opts.min_state_start {
            if d0.shape() != (m, *n_states) || d0.iter().any(|x| !x.is_finite()) {
                return Err(RfaError::InvalidOption {
                    name: "min_state_start",
                    message: format!(
                        "D is {}×{}, must be a finite {m}×{n_states} (n_rows × n_states) matrix",
                        d0.nrows(),
                        d0.ncols()
                    ),
                });
            }
        }
        if !(tol.is_finite() && *tol >= 0.0) {
            return Err(RfaError::InvalidOption { name: "tol", message: format!("{tol} (must be finite and >= 0)") });
        }
    }
    Ok(gamma)
}

/// Refuses a lag count the fitted points cannot determine (unknowns per element, worst case).
fn check_unknowns(
    table: &GafTable,
    a1_fixed: &[bool],
    use_a2: bool,
    n_pos: usize,
    n_lags: usize,
) -> Result<(), RfaError> {
    let nk = table.k.len();
    // Unknown count per element (worst case over elements).
    let any_free_a1 = a1_fixed.iter().any(|&f| !f);
    let n_loc = usize::from(any_free_a1) + usize::from(use_a2);
    let n_free = n_loc + n_lags;
    let has_k0 = table.k[0] == 0.0;
    let n_eq = 2 * n_pos + usize::from(has_k0);
    let n_unk = n_free + usize::from(has_k0);
    if n_eq <= n_unk {
        let mut what = Vec::new();
        if has_k0 {
            what.push("A0 (from the k = 0 equation)".to_string());
        }
        if any_free_a1 {
            what.push("A1".into());
        }
        if use_a2 {
            what.push("A2".into());
        }
        what.push(format!("{n_lags} lag terms"));
        let max_unknowns = n_eq.saturating_sub(1);
        let message = format!(
            "requested {n_lags} lag roots but only {nk} k values support at most {max_unknowns} unknowns per \
             element ({n_eq} real equations: 2 per k > 0 with nonzero weight{}; this fit needs {n_unk}: {})",
            if has_k0 { ", 1 at k = 0" } else { "" },
            what.join(", ")
        );
        return Err(RfaError::Underdetermined { n_lags, max_unknowns, message });
    }
    Ok(())
}

/// Warnings about the lag roots themselves.
fn lag_warnings(gamma: &[f64], k_max: f64) -> Vec<String> {
    let mut warnings = Vec::new();
    for (l, &g) in gamma.iter().enumerate() {
        if g > 5.0 * k_max {
            warnings.push(format!(
                "lag root γ_{} = {g} is far above k_max = {k_max}: its term is nearly \
                 indistinguishable from A1/A2 on the data",
                l + 1
            ));
        }
    }
    warnings
}

impl<'a> Prep<'a> {
    pub fn new(table: &'a GafTable, opts: &FitOptions) -> Result<Self, RfaError> {
        table.validate()?;
        let (m, n) = (table.n_rows(), table.n_cols());
        let nk = table.k.len();
        let k_max = table.k_max();
        let mut warnings = Vec::new();

        if !(opts.zero_floor.is_finite() && opts.zero_floor >= 0.0) {
            return Err(RfaError::InvalidOption {
                name: "zero_floor",
                message: format!("{} (must be finite and >= 0)", opts.zero_floor),
            });
        }
        if let Some(kr) = opts.k_max_required {
            if !(kr.is_finite() && kr > 0.0) {
                return Err(RfaError::InvalidOption {
                    name: "k_max_required",
                    message: format!("{kr} (must be finite and > 0)"),
                });
            }
            if k_max < kr {
                warnings.push(format!(
                    "k_max = {k_max} of the table is below the required ω_max·b/V = {kr}: the RFA \
                     is extrapolated above k_max"
                ));
            }
        }

        let gamma = lag_roots(opts, m, k_max)?;

        let w: Vec<f64> = match &opts.weights {
            None => vec![1.0; nk],
            Some(w) => {
                if w.len() != nk {
                    return Err(RfaError::WeightCount { n_weights: w.len(), n_k: nk });
                }
                for (i, &v) in w.iter().enumerate() {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(RfaError::BadWeight { index: i, value: v });
                    }
                }
                w.clone()
            }
        };
        let pos: Vec<usize> = (0..nk).filter(|&i| table.k[i] > 0.0 && w[i] > 0.0).collect();
        let kp: Vec<f64> = pos.iter().map(|&i| table.k[i]).collect();
        let wp: Vec<f64> = pos.iter().map(|&i| w[i]).collect();

        // Slope constraint.
        let mut a1_fixed = vec![false; m];
        match &opts.slope_rows {
            SlopeConstraint::None => {}
            SlopeConstraint::All => a1_fixed.iter_mut().for_each(|f| *f = true),
            SlopeConstraint::Rows(rows) => {
                for &r in rows {
                    if r >= m {
                        return Err(RfaError::SlopeRowOutOfRange { row: r, n_rows: m });
                    }
                    a1_fixed[r] = true;
                }
            }
        }
        let mut a1_fix = DMatrix::zeros(m, n);
        let mut slope_k = None;
        if a1_fixed.iter().any(|&f| f) {
            let i0 = table.k.iter().position(|&k| k > 0.0).expect("validated: some k > 0");
            let k0 = table.k[i0];
            slope_k = Some(k0);
            for i in 0..m {
                if a1_fixed[i] {
                    for j in 0..n {
                        a1_fix[(i, j)] = table.q[i0][(i, j)].im / k0;
                    }
                }
            }
        }

        check_unknowns(table, &a1_fixed, opts.use_a2, pos.len(), gamma.len())?;
        let has_k0 = table.k[0] == 0.0;

        let (a0, a0_source) = q0_of_valid(table);
        if has_k0 {
            let scale = table.q.iter().flat_map(|q| q.iter()).fold(0.0f64, |a, z| a.max(z.norm()));
            let im0 = table.q[0].iter().fold(0.0f64, |a, z| a.max(z.im.abs()));
            if im0 > 1e-12 * scale {
                warnings.push(format!(
                    "Im Q(0) is not zero (max |Im Q(0)| = {im0:.3e}, max |Q| = {scale:.3e}); it is \
                     ignored (A0 = Re Q(0))"
                ));
            }
        } else {
            warnings.push(format!("table starts at k = {} > 0: A0 = Q(0) {a0_source}", table.k[0]));
        }

        // Normalisers.
        let mut emax = DMatrix::<f64>::zeros(m, n);
        for q in &table.q {
            for i in 0..m {
                for j in 0..n {
                    emax[(i, j)] = emax[(i, j)].max(q[(i, j)].norm());
                }
            }
        }
        let rmax: Vec<f64> = (0..m).map(|i| emax.row(i).max()).collect();
        let cmax: Vec<f64> = (0..n).map(|j| emax.column(j).max()).collect();
        let qmax = emax.max();
        let norm = DMatrix::from_fn(m, n, |i, j| {
            if rmax[i] == 0.0 || cmax[j] == 0.0 {
                0.0
            } else {
                emax[(i, j)].max(opts.zero_floor * (rmax[i] * cmax[j]).sqrt()).max(1e-4 * opts.zero_floor * qmax)
            }
        });
        let mut fitw = norm.map(|v| {
            if v == 0.0 {
                0.0
            } else if opts.normalise {
                1.0 / v
            } else {
                1.0
            }
        });
        if let Some(ew) = &opts.element_weights {
            if ew.shape() != (m, n) || ew.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(RfaError::InvalidOption {
                    name: "element_weights",
                    message: format!(
                        "is {}x{}, must be a finite non-negative {m}x{n} (rows x columns) matrix",
                        ew.nrows(),
                        ew.ncols()
                    ),
                });
            }
            for i in 0..m {
                for j in 0..n {
                    if fitw[(i, j)] > 0.0 {
                        fitw[(i, j)] = ew[(i, j)];
                    }
                }
            }
        }

        let pointw = match &opts.point_weights {
            None => None,
            Some(pw) => {
                if matches!(opts.method, FitMethod::MinimumState { .. }) {
                    return Err(RfaError::InvalidOption {
                        name: "point_weights",
                        message: "per-(k, element) weights need the Roger fit (minimum-state shares its lag states)"
                            .into(),
                    });
                }
                if pw.len() != nk
                    || pw.iter().any(|w| w.shape() != (m, n) || w.iter().any(|x| !(x.is_finite() && *x >= 0.0)))
                {
                    return Err(RfaError::InvalidOption {
                        name: "point_weights",
                        message: format!("must be {nk} finite non-negative {m}x{n} matrices (one per k)"),
                    });
                }
                Some(pos.iter().map(|&i| pw[i].clone()).collect())
            }
        };
        let base_warnings = warnings.len();
        warnings.extend(lag_warnings(&gamma, k_max));

        Ok(Prep {
            table,
            m,
            n,
            pos,
            kp,
            wp,
            gamma,
            use_a2: opts.use_a2,
            a0,
            a0_source,
            a1_fixed,
            a1_fix,
            slope_k,
            norm,
            fitw,
            pointw,
            warnings,
            base_warnings,
            start: opts.min_state_start.clone(),
        })
    }

    /// The same problem with the lag roots (and minimum-state start) of `opts`: equal to
    /// `Prep::new(table, opts)` for options that differ from this problem's only in `lags` and
    /// `min_state_start` (the table's checks, weights and normalisers do not depend on them and
    /// are kept), at a fraction of the cost; the lag-root search builds one per evaluation.
    pub fn with_lags(&self, opts: &FitOptions) -> Result<Prep<'a>, RfaError> {
        let k_max = self.table.k_max();
        let gamma = lag_roots(opts, self.m, k_max)?;
        check_unknowns(self.table, &self.a1_fixed, self.use_a2, self.pos.len(), gamma.len())?;
        let mut warnings = self.warnings[..self.base_warnings].to_vec();
        warnings.extend(lag_warnings(&gamma, k_max));
        Ok(Prep {
            table: self.table,
            m: self.m,
            n: self.n,
            pos: self.pos.clone(),
            kp: self.kp.clone(),
            wp: self.wp.clone(),
            gamma,
            use_a2: self.use_a2,
            a0: self.a0.clone(),
            a0_source: self.a0_source.clone(),
            a1_fixed: self.a1_fixed.clone(),
            a1_fix: self.a1_fix.clone(),
            slope_k: self.slope_k,
            norm: self.norm.clone(),
            fitw: self.fitw.clone(),
            pointw: self.pointw.clone(),
            warnings,
            base_warnings: self.base_warnings,
            start: opts.min_state_start.clone(),
        })
    }

    /// Weighted target of element (i,j), stacked [re, im] per fitted point:
    /// w_k·(Q_ij(ik) − A0_ij − [fixed] ik·A1fix_ij).
    pub fn target(&self, i: usize, j: usize) -> Vec<f64> {
        let mut t = Vec::with_capacity(2 * self.pos.len());
        for (p, &idx) in self.pos.iter().enumerate() {
            let z = self.table.q[idx][(i, j)];
            let (k, w) = (self.kp[p], self.wp[p]);
            let a1 = if self.a1_fixed[i] { self.a1_fix[(i, j)] } else { 0.0 };
            t.push(w * (z.re - self.a0[(i, j)]));
            t.push(w * (z.im - k * a1));
        }
        t
    }

    /// Weight of element (i, j) at fitted point p: the point weight where given, else 1 (the
    /// element's `fitw` then scales it uniformly).
    pub fn point_weight(&self, p: usize, i: usize, j: usize) -> f64 {
        self.pointw.as_ref().map_or(1.0, |w| w[p][(i, j)])
    }

    /// Local (per-element) design columns: [A1 (if free)], [A2 (if used)], each of length 2·P.
    pub fn local_basis(&self, a1_free: bool) -> Vec<Vec<f64>> {
        let mut cols = Vec::new();
        if a1_free {
            cols.push(self.kp.iter().zip(&self.wp).flat_map(|(&k, &w)| [0.0, w * k]).collect());
        }
        if self.use_a2 {
            cols.push(self.kp.iter().zip(&self.wp).flat_map(|(&k, &w)| [-w * k * k, 0.0]).collect());
        }
        cols
    }

    /// Lag design Λ (2P × n_gamma) of a row with A1 free (`slope_fixed = false`: w·k²/(k²+γ²) in
    /// the real rows, w·kγ/(k²+γ²) in the imaginary rows) or with its
    /// total low-frequency slope fixed: there A1 = S − Σ_l A_l/γ_l, so a lag's imaginary column
    /// becomes kγ/(k²+γ²) − k/γ = −k³/(γ(k²+γ²)) (the real column is unchanged).
    pub fn lag_basis_for(&self, slope_fixed: bool) -> DMatrix<f64> {
        let p = self.pos.len();
        DMatrix::from_fn(2 * p, self.gamma.len(), |r, a| {
            let (k, w, g) = (self.kp[r / 2], self.wp[r / 2], self.gamma[a]);
            let den = k * k + g * g;
            if r % 2 == 0 {
                w * k * k / den
            } else if slope_fixed {
                -w * k * k * k / (g * den)
            } else {
                w * k * g / den
            }
        })
    }

    /// A1 of a slope-fixed element from its lag coefficients: S − Σ_l c_l/γ_l.
    pub fn a1_of_fixed(&self, i: usize, j: usize, lag_coeffs: impl Iterator<Item = (f64, f64)>) -> f64 {
        let mut a1 = self.a1_fix[(i, j)];
        for (c, g) in lag_coeffs {
            a1 -= c / g;
        }
        a1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_lags_is_new_with_those_lags() {
        // A 3 × 2 table over 7 k with element weights, a slope-fixed row and point weights: the
        // problem rebuilt in its lag roots equals the one built from scratch, field by field,
        // and refuses what `new` refuses (a lag count the points cannot determine).
        let ks = vec![0.0, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0];
        let q: Vec<DMatrix<Complex<f64>>> = ks
            .iter()
            .map(|&k: &f64| {
                DMatrix::from_fn(3, 2, |i, j| {
                    Complex::new(1.0 + i as f64 - k * k * (j as f64 + 0.5), k * (0.3 + i as f64) / (1.0 + k))
                })
            })
            .collect();
        let t = GafTable::new(ks.clone(), q).unwrap();
        let mut o = FitOptions::roger(LagRule::List(vec![0.2, 0.6]));
        o.point_weights =
            Some(ks.iter().map(|&k| DMatrix::from_fn(3, 2, |i, j| 1.0 + k + (i * 2 + j) as f64 * 0.1)).collect());
        let base = Prep::new(&t, &o).unwrap();
        for lags in [vec![0.1], vec![0.05, 0.3, 9.0], vec![0.15, 0.45, 0.8]] {
            let mut o2 = o.clone();
            o2.lags = LagRule::List(lags.clone());
            let (a, b) = (Prep::new(&t, &o2).unwrap(), base.with_lags(&o2).unwrap());
            assert_eq!(a.gamma, b.gamma);
            assert_eq!(a.warnings, b.warnings, "{lags:?}");
            assert_eq!(
                (&a.pos, &a.kp, &a.wp, &a.a1_fixed, &a.slope_k),
                (&b.pos, &b.kp, &b.wp, &b.a1_fixed, &b.slope_k)
            );
            assert_eq!(
                (&a.a0, &a.a1_fix, &a.norm, &a.fitw, &a.pointw),
                (&b.a0, &b.a1_fix, &b.norm, &b.fitw, &b.pointw)
            );
        }
        let mut o3 = o.clone();
        o3.lags = LagRule::List((1..=12).map(|l| 0.1 * l as f64).collect());
        assert_eq!(Prep::new(&t, &o3).err(), base.with_lags(&o3).err());
        assert!(matches!(base.with_lags(&o3), Err(RfaError::Underdetermined { .. })));
    }

    #[test]
    fn lag_rules_match_the_notes() {
        // formulation.md §2: ZAERO n = 5, k_max = 1 → 0.0472, 0.1889, 0.4250, 0.7556, 1.1806.
        let g = LagRule::Zaero { n: 5 }.roots(1.0).unwrap();
        let want = [0.0472, 0.1889, 0.4250, 0.7556, 1.1806];
        for (a, b) in g.iter().zip(want) {
            assert!((a - b).abs() < 5e-5, "{a} vs {b}");
        }
        assert_eq!(LagRule::Roger { n: 3 }.roots(1.5).unwrap(), vec![1.5, 0.75, 0.5]);
        assert_eq!(LagRule::List(vec![]).roots(1.0).unwrap(), Vec::<f64>::new());
    }

    #[test]
    fn q0_extrapolation_is_even_in_k() {
        // Re Q = 2 − 3k²: any two or three k > 0 give Q(0) = 2 exactly (up to rounding).
        for ks in [vec![0.1], vec![0.1, 0.3], vec![0.1, 0.3, 0.7, 1.0]] {
            let q = ks.iter().map(|&k: &f64| DMatrix::from_element(1, 1, Complex::new(2.0 - 3.0 * k * k, k))).collect();
            let t = GafTable::new(ks.clone(), q).unwrap();
            let q0 = extrapolate_q0(&t)[(0, 0)];
            let want = if ks.len() == 1 { 2.0 - 3.0 * 0.01 } else { 2.0 };
            assert!((q0 - want).abs() < 1e-13, "{ks:?}: {q0}");
        }
    }

    #[test]
    fn normalisers_floor_round_off_and_skip_zero_rows() {
        // Row 0 zero, element (1,1) round-off next to O(1) data.
        let q: Vec<DMatrix<Complex<f64>>> = [0.0, 0.5, 1.0]
            .iter()
            .map(|&k| {
                DMatrix::from_row_slice(
                    2,
                    2,
                    &[Complex::new(0.0, 0.0), Complex::new(0.0, 0.0), Complex::new(1.0, k), Complex::new(1e-15, 0.0)],
                )
            })
            .collect();
        let t = GafTable::new(vec![0.0, 0.5, 1.0], q).unwrap();
        let opts = FitOptions::roger(LagRule::List(vec![0.3]));
        let p = Prep::new(&t, &opts).unwrap();
        assert_eq!(p.norm[(0, 0)], 0.0);
        assert_eq!(p.fitw[(0, 1)], 0.0);
        assert!((p.norm[(1, 0)] - 2f64.sqrt()).abs() < 1e-15);
        // Column 1 has only the round-off entry: R_1 = √2, C_1 = 1e-15, Q_max = √2; the
        // table-wide floor 1e-4·1e-6·√2 is above 1e-6·sqrt(√2·1e-15) here.
        let rc = 1e-6 * (2f64.sqrt() * 1e-15).sqrt();
        let global = 1e-10 * 2f64.sqrt();
        assert!(global > rc);
        assert!((p.norm[(1, 1)] - global).abs() < 1e-25, "{}", p.norm[(1, 1)]);
    }
}
