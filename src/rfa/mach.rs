//! RFAs of several Mach numbers with one shared lag set, and their interpolation in Mach.
//!
//! A case may tabulate its generalized aerodynamic forces Q(ik) at several Mach numbers. This
//! module owns the step "one table per Mach → one plant that can be evaluated at any Mach inside
//! the tabulated range":
//!
//! * [`fit_at_held_lags`]: the RFA of a further Mach table with the lag states of a fitted
//!   (primary) RFA held: D and R (the lag roots and the way the lag states reach the rows) are
//!   the primary's, and only A0 = Q(0), A1, A2 (optional) and E are fitted, per column by linear
//!   least squares (row-normalised, per-k weighted; the fit of the gust columns in `added.rs`,
//!   with A2 as an extra unknown).
//! * [`MachFamily`]: the per-Mach coefficient sets, validated to share D and R, and
//!   [`MachFamily::at`], their linear interpolation in Mach between the two bracketing tables.
//! * [`interpolate_tables`]: the same linear interpolation of two tables Q(ik), the reference
//!   for a p-k analysis at an intermediate Mach.
//!
//! # Why one lag set
//!
//! With D and R shared, the aerodynamic lag states have the same number and the same meaning
//! (roots and row directions) at every Mach: the state dimension and the state basis of the
//! plant do not change with Mach, so a plant can move through Mach (a scheduled or a
//! time-varying model) without a change of states. The coefficients that vary (A0, A1, A2, E)
//! enter Q(p) = A0 + A1 p + A2 p² + D (pI − R)⁻¹ E p linearly, so interpolating them linearly in
//! Mach gives exactly the linear interpolation of the fitted Q(p) of the two tables at every p:
//! interpolating the RFA is interpolating the tables (as fitted), with no new states. DLR's Loads
//! Kernel shares the lag set the same way (one Roger RFA per Mach set, all with the poles
//! k_max/l of the common k list) but uses the one set a load case names; the interpolation
//! between sets is this module's.
//!
//! # Limits
//!
//! * No extrapolation: a Mach outside [min, max] of the tabulated Mach numbers is refused
//!   ([`MachError::OutsideTables`]); only [`MACH_TOLERANCE`] of slack is allowed at the ends.
//!   A family of one table returns that table's RFA at any Mach (the caller reports that it is
//!   used outside its own Mach).
//! * The held-lag fit can be no better than the primary's lag set allows at the other Mach;
//!   its per-k error ([`HeldLagFit`]) is the measure to report.
//! * Linear in Mach: between widely spaced tables (or across the transonic range) the true Q
//!   is not linear in Mach; that is a property of the tabulation, not checked here.

use nalgebra::{Complex, DMatrix};

use super::added::fit_columns_held;
use super::{GafTable, Rfa, RfaError};

/// Absolute slack at the ends of the tabulated Mach range: a Mach within it of the smallest or
/// largest tabulated Mach is taken as that Mach.
pub const MACH_TOLERANCE: f64 = 1e-9;

/// Quality of a [`fit_at_held_lags`] fit.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldLagFit {
    /// Max over fitted k of ‖Q_fit(ik) − Q(ik)‖_F / ‖Q(ik)‖_F (0 at a k where ‖Q(ik)‖ = 0).
    pub max_k_error: f64,
    /// Same, per tabulated k (NaN where the weight is 0 or k = 0).
    pub k_error: Vec<f64>,
}

/// Errors of the Mach family and the table interpolation. Each message names the Mach and the
/// matrix or k concerned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MachError {
    #[error("a Mach family needs at least one table (none given)")]
    Empty,
    #[error("{n_mach} Mach numbers given for {n_rfa} RFAs")]
    CountMismatch { n_mach: usize, n_rfa: usize },
    #[error("Mach {mach} is not a finite number")]
    NonFiniteMach { mach: f64 },
    #[error("tabulated Mach {mach} is not a finite number >= 0")]
    BadTabulatedMach { mach: f64 },
    #[error("Mach {mach} is tabulated twice")]
    DuplicateMach { mach: f64 },
    #[error("tabulated Mach numbers are not strictly increasing at index {index} (Mach {mach} after Mach {prev})")]
    NotIncreasing { index: usize, mach: f64, prev: f64 },
    #[error("Mach {mach} is outside the tabulated Mach range {min} to {max} (no extrapolation)")]
    OutsideTables { mach: f64, min: f64, max: f64 },
    #[error("RFA at Mach {mach}: {matrix} is {rows}×{cols}, expected {want_rows}×{want_cols}")]
    Shape { mach: f64, matrix: &'static str, rows: usize, cols: usize, want_rows: usize, want_cols: usize },
    #[error("RFA at Mach {mach}: {matrix} has a non-finite entry")]
    NonFiniteCoefficient { mach: f64, matrix: &'static str },
    #[error(
        "RFA at Mach {mach}: {matrix} differs from the one at Mach {reference} (all Mach tables must share \
         one lag set; fit them with fit_at_held_lags)"
    )]
    LagMismatch { mach: f64, matrix: &'static str, reference: f64 },
    #[error("table at Mach {mach}: {source}")]
    Table { mach: f64, source: RfaError },
    #[error("the tables at Mach {mach_a} and Mach {mach_b} differ in size ({rows_a}×{cols_a} vs {rows_b}×{cols_b})")]
    TableShape { mach_a: f64, mach_b: f64, rows_a: usize, cols_a: usize, rows_b: usize, cols_b: usize },
    #[error(
        "the tables at Mach {mach_a} and Mach {mach_b} have different k lists: first difference at index \
         {index} ({} vs {})",
        k_text(.k_a),
        k_text(.k_b)
    )]
    KMismatch { mach_a: f64, mach_b: f64, index: usize, k_a: Option<f64>, k_b: Option<f64> },
    #[error("both tables are at Mach {mach}: nothing to interpolate between")]
    SameMach { mach: f64 },
}

fn k_text(k: &Option<f64>) -> String {
    match k {
        Some(k) => format!("k = {k}"),
        None => "no k".to_string(),
    }
}

/// The RFA of `table` with `primary`'s lag states held: D and R are `primary`'s, A0 = Q(0) of
/// the table (Re Q at k = 0, or extrapolated as [`super::extrapolate_q0`] does), and A1, A2 (if
/// `fit_a2`, else A2 = 0) and E are fitted by linear least squares per column, rows normalised by
/// max_k |Q_ij| and residuals weighted by `weights` (one per tabulated k, finite and ≥ 0; None:
/// 1 for every k > 0). The table must have `primary`'s rows and columns; its k list may differ.
///
/// Applied to the table `primary` was fitted to (with the same weights and A2 setting), a Roger
/// `primary` is reproduced to round-off: each of its lag matrices spans its rows, so the column
/// problem separates into Roger's element problems.
pub fn fit_at_held_lags(
    primary: &Rfa,
    table: &GafTable,
    weights: Option<&[f64]>,
    fit_a2: bool,
) -> Result<(Rfa, HeldLagFit), RfaError> {
    table.validate()?;
    let (m, n, na) = (primary.n_rows(), primary.n_cols(), primary.n_lag_states());
    let shapes = [
        ("A1", primary.a1.shape(), (m, n)),
        ("A2", primary.a2.shape(), (m, n)),
        ("D", primary.d.shape(), (m, na)),
        ("E", primary.e.shape(), (na, n)),
    ];
    for (name, got, want) in shapes {
        if got != want {
            return Err(RfaError::InvalidOption {
                name: "held-lag primary RFA",
                message: format!("{name} is {}×{}, expected {}×{}", got.0, got.1, want.0, want.1),
            });
        }
    }
    if (table.n_rows(), table.n_cols()) != (m, n) {
        return Err(RfaError::InvalidOption {
            name: "held-lag table",
            message: format!("table is {}×{}, the primary RFA {m}×{n}", table.n_rows(), table.n_cols()),
        });
    }
    for (a, &r) in primary.r.iter().enumerate() {
        if !r.is_finite() {
            return Err(RfaError::NonFiniteLag { index: a + 1, value: -r });
        }
        if r >= 0.0 {
            return Err(RfaError::UnstableLag { index: a + 1, value: -r });
        }
    }
    if primary.d.iter().any(|x| !x.is_finite()) {
        return Err(RfaError::InvalidOption {
            name: "held-lag primary RFA",
            message: "D has a non-finite entry".into(),
        });
    }
    let nk = table.k.len();
    if let Some(w) = weights {
        if w.len() != nk {
            return Err(RfaError::WeightCount { n_weights: w.len(), n_k: nk });
        }
        if let Some((index, &value)) = w.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0)) {
            return Err(RfaError::BadWeight { index, value });
        }
    }
    let n_fit = (0..nk).filter(|&i| table.k[i] > 0.0 && weights.is_none_or(|w| w[i] > 0.0)).count();
    if n_fit == 0 {
        return Err(RfaError::InvalidOption {
            name: "weights",
            message: "every k > 0 has weight 0: nothing to fit".into(),
        });
    }
    // The primary's own count rule per element: A1, A2 (if fitted) and one lag term per root
    // need fewer unknowns than the 2 real equations per fitted k.
    let n_roots = primary.lag_roots().len();
    let n_eq = 2 * n_fit;
    let n_unk = 1 + usize::from(fit_a2) + n_roots;
    if n_eq <= n_unk {
        return Err(RfaError::Underdetermined {
            n_lags: n_roots,
            max_unknowns: n_eq.saturating_sub(1),
            message: format!(
                "the held lag set has {n_roots} roots but only {n_fit} fitted k values ({n_eq} real equations \
                 per element) for {n_unk} unknowns per element (A1{}, {n_roots} lag terms)",
                if fit_a2 { ", A2" } else { "" }
            ),
        });
    }
    let held = fit_columns_held(primary, table, weights, fit_a2)?;
    let rfa = Rfa {
        a0: held.a0,
        a1: held.a1,
        a2: held.a2,
        d: primary.d.clone(),
        r: primary.r.clone(),
        e: held.e,
        method: primary.method.clone(),
    };
    Ok((rfa, HeldLagFit { max_k_error: held.max_k_error, k_error: held.k_error }))
}

/// RFAs at strictly increasing Mach numbers, all with the same D and R and the same shapes
/// (build with [`MachFamily::new`], which checks this).
#[derive(Debug, Clone, PartialEq)]
pub struct MachFamily {
    pub mach: Vec<f64>,
    pub rfa: Vec<Rfa>,
}

impl MachFamily {
    /// Validates and sorts the family: Mach numbers finite, ≥ 0 and distinct (sorted increasing,
    /// the RFAs permuted with them), every RFA of the first one's shapes with finite
    /// coefficients, and D and R identical (bit for bit) to those of the RFA at the smallest Mach.
    pub fn new(mach: Vec<f64>, rfa: Vec<Rfa>) -> Result<Self, MachError> {
        if mach.len() != rfa.len() {
            return Err(MachError::CountMismatch { n_mach: mach.len(), n_rfa: rfa.len() });
        }
        if mach.is_empty() {
            return Err(MachError::Empty);
        }
        if let Some(&bad) = mach.iter().find(|m| !(m.is_finite() && **m >= 0.0)) {
            return Err(MachError::BadTabulatedMach { mach: bad });
        }
        let mut pairs: Vec<(f64, Rfa)> = mach.into_iter().zip(rfa).collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        if let Some(w) = pairs.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(MachError::DuplicateMach { mach: w[0].0 });
        }
        let (mach, rfa): (Vec<f64>, Vec<Rfa>) = pairs.into_iter().unzip();
        let reference = &rfa[0];
        let (m, n, na) = (reference.n_rows(), reference.n_cols(), reference.n_lag_states());
        for (&mc, x) in mach.iter().zip(&rfa) {
            let shapes = [
                ("A0", x.a0.shape(), (m, n)),
                ("A1", x.a1.shape(), (m, n)),
                ("A2", x.a2.shape(), (m, n)),
                ("D", x.d.shape(), (m, na)),
                ("R", (x.r.len(), 1), (na, 1)),
                ("E", x.e.shape(), (na, n)),
            ];
            for (matrix, got, want) in shapes {
                if got != want {
                    return Err(MachError::Shape {
                        mach: mc,
                        matrix,
                        rows: got.0,
                        cols: got.1,
                        want_rows: want.0,
                        want_cols: want.1,
                    });
                }
            }
            let values: [(&'static str, &[f64]); 6] = [
                ("A0", x.a0.as_slice()),
                ("A1", x.a1.as_slice()),
                ("A2", x.a2.as_slice()),
                ("D", x.d.as_slice()),
                ("R", x.r.as_slice()),
                ("E", x.e.as_slice()),
            ];
            for (matrix, v) in values {
                if v.iter().any(|z| !z.is_finite()) {
                    return Err(MachError::NonFiniteCoefficient { mach: mc, matrix });
                }
            }
            if x.d != reference.d {
                return Err(MachError::LagMismatch { mach: mc, matrix: "D", reference: mach[0] });
            }
            if x.r != reference.r {
                return Err(MachError::LagMismatch { mach: mc, matrix: "R", reference: mach[0] });
            }
        }
        Ok(MachFamily { mach, rfa })
    }

    /// The two tables used at `mach` and the weight t of the second, as (i, j, t): the RFA at
    /// `mach` is `(1 − t)·rfa[i] + t·rfa[j]`. At a tabulated Mach (and within [`MACH_TOLERANCE`] of the
    /// ends) i = j and t = 0; a family of one table gives (0, 0, 0) for every finite Mach.
    pub fn bracket(&self, mach: f64) -> Result<(usize, usize, f64), MachError> {
        if self.mach.len() != self.rfa.len() {
            return Err(MachError::CountMismatch { n_mach: self.mach.len(), n_rfa: self.rfa.len() });
        }
        if self.mach.is_empty() {
            return Err(MachError::Empty);
        }
        if !mach.is_finite() {
            return Err(MachError::NonFiniteMach { mach });
        }
        for (index, w) in self.mach.windows(2).enumerate() {
            if w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less) {
                return Err(MachError::NotIncreasing { index: index + 1, mach: w[1], prev: w[0] });
            }
        }
        let last = self.mach.len() - 1;
        if last == 0 {
            return Ok((0, 0, 0.0));
        }
        let (min, max) = (self.mach[0], self.mach[last]);
        if !(mach >= min - MACH_TOLERANCE && mach <= max + MACH_TOLERANCE) {
            return Err(MachError::OutsideTables { mach, min, max });
        }
        let mc = mach.clamp(min, max);
        if let Some(i) = self.mach.iter().position(|&x| x == mc) {
            return Ok((i, i, 0.0));
        }
        // min < mc < max and mc is not tabulated: 1 ≤ j ≤ last.
        let j = self.mach.partition_point(|&x| x < mc);
        let i = j - 1;
        Ok((i, j, (mc - self.mach[i]) / (self.mach[j] - self.mach[i])))
    }

    /// The RFA at `mach`: A0, A1, A2 and E interpolated linearly between the bracketing tables
    /// (D and R shared); at a tabulated Mach a copy of that table's RFA (no arithmetic). Refuses
    /// a Mach outside the tabulated range of a family of two or more tables, and NaN.
    pub fn at(&self, mach: f64) -> Result<Rfa, MachError> {
        let (i, j, t) = self.bracket(mach)?;
        if i == j || t == 0.0 {
            return Ok(self.rfa[i].clone());
        }
        if t == 1.0 {
            return Ok(self.rfa[j].clone());
        }
        let (a, b) = (&self.rfa[i], &self.rfa[j]);
        let lerp = |x: &DMatrix<f64>, y: &DMatrix<f64>| x.zip_map(y, |x, y| (1.0 - t) * x + t * y);
        Ok(Rfa {
            a0: lerp(&a.a0, &b.a0),
            a1: lerp(&a.a1, &b.a1),
            a2: lerp(&a.a2, &b.a2),
            d: a.d.clone(),
            r: a.r.clone(),
            e: lerp(&a.e, &b.e),
            method: a.method.clone(),
        })
    }
}

/// Element-wise linear interpolation in Mach of two tables with the same k list and size: the
/// table at `mach` between `a` (at `mach_a`) and `b` (at `mach_b`), a copy of `a` or `b` at
/// their own Mach. Refuses a Mach outside [min, max] of the two (beyond [`MACH_TOLERANCE`]).
pub fn interpolate_tables(
    a: &GafTable,
    mach_a: f64,
    b: &GafTable,
    mach_b: f64,
    mach: f64,
) -> Result<GafTable, MachError> {
    for mc in [mach_a, mach_b] {
        if !(mc.is_finite() && mc >= 0.0) {
            return Err(MachError::BadTabulatedMach { mach: mc });
        }
    }
    if !mach.is_finite() {
        return Err(MachError::NonFiniteMach { mach });
    }
    a.validate().map_err(|source| MachError::Table { mach: mach_a, source })?;
    b.validate().map_err(|source| MachError::Table { mach: mach_b, source })?;
    if mach_a == mach_b {
        return Err(MachError::SameMach { mach: mach_a });
    }
    let nk = a.k.len().max(b.k.len());
    if let Some(index) = (0..nk).find(|&i| a.k.get(i) != b.k.get(i)) {
        return Err(MachError::KMismatch {
            mach_a,
            mach_b,
            index,
            k_a: a.k.get(index).copied(),
            k_b: b.k.get(index).copied(),
        });
    }
    let (sa, sb) = ((a.n_rows(), a.n_cols()), (b.n_rows(), b.n_cols()));
    if sa != sb {
        return Err(MachError::TableShape { mach_a, mach_b, rows_a: sa.0, cols_a: sa.1, rows_b: sb.0, cols_b: sb.1 });
    }
    let (min, max) = (mach_a.min(mach_b), mach_a.max(mach_b));
    if !(mach >= min - MACH_TOLERANCE && mach <= max + MACH_TOLERANCE) {
        return Err(MachError::OutsideTables { mach, min, max });
    }
    let mc = mach.clamp(min, max);
    if mc == mach_a {
        return Ok(a.clone());
    }
    if mc == mach_b {
        return Ok(b.clone());
    }
    let t = (mc - mach_a) / (mach_b - mach_a);
    let q = a.q.iter().zip(&b.q).map(|(x, y)| x.zip_map(y, |x: Complex<f64>, y| x * (1.0 - t) + y * t)).collect();
    Ok(GafTable { k: a.k.clone(), q })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rfa::{fit, FitOptions, LagRule};
    use nalgebra::DVector;

    const EPS: f64 = f64::EPSILON;

    /// ‖x − y‖_F / ‖y‖_F (absolute if y = 0).
    fn rel(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
        let d = (x - y).norm();
        let s = y.norm();
        if s > 0.0 {
            d / s
        } else {
            d
        }
    }

    fn rel_c(x: &DMatrix<Complex<f64>>, y: &DMatrix<Complex<f64>>) -> f64 {
        let d = (x - y).norm();
        let s = y.norm();
        if s > 0.0 {
            d / s
        } else {
            d
        }
    }

    fn bits(x: &DMatrix<f64>) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    fn assert_bit_identical(x: &Rfa, y: &Rfa) {
        assert_eq!(bits(&x.a0), bits(&y.a0), "A0");
        assert_eq!(bits(&x.a1), bits(&y.a1), "A1");
        assert_eq!(bits(&x.a2), bits(&y.a2), "A2");
        assert_eq!(bits(&x.d), bits(&y.d), "D");
        assert_eq!(
            x.r.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            y.r.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(bits(&x.e), bits(&y.e), "E");
    }

    fn table_of(rfa: &Rfa, ks: &[f64]) -> GafTable {
        GafTable::new(ks.to_vec(), ks.iter().map(|&k| rfa.eval_k(k)).collect()).unwrap()
    }

    /// A deterministic, "generic" m × n matrix (no structure, entries of order one).
    fn generic(m: usize, n: usize, seed: f64) -> DMatrix<f64> {
        DMatrix::from_fn(m, n, |i, j| (seed + 1.7 * i as f64 + 0.61 * j as f64 + 0.37 * (i * j) as f64).sin())
    }

    const KS: [f64; 10] = [0.0, 0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0];

    /// A minimum-state-like lag set: 3 rows, 3 states with distinct roots, full D.
    fn lag_set() -> (DMatrix<f64>, DVector<f64>) {
        (generic(3, 3, 0.3), DVector::from_vec(vec![-0.15, -0.5, -1.3]))
    }

    fn rfa_with(d: &DMatrix<f64>, r: &DVector<f64>, seed: f64) -> Rfa {
        let (m, na) = d.shape();
        let n = 2;
        Rfa {
            a0: generic(m, n, seed),
            a1: generic(m, n, seed + 1.0),
            a2: generic(m, n, seed + 2.0) * 0.1,
            d: d.clone(),
            r: r.clone(),
            e: generic(na, n, seed + 3.0),
            method: "minimum-state".into(),
        }
    }

    /// A family of three RFAs at Mach 0.8, 0.0, 0.5 (given unsorted) with one lag set.
    fn family() -> (MachFamily, Vec<Rfa>) {
        let (d, r) = lag_set();
        let rfas = vec![rfa_with(&d, &r, 0.0), rfa_with(&d, &r, 10.0), rfa_with(&d, &r, 20.0)];
        let fam = MachFamily::new(vec![0.8, 0.0, 0.5], rfas.clone()).unwrap();
        (fam, rfas)
    }

    /// A table generated from A0 + A1 p + A2 p² + D (pI − R)⁻¹ E p with the primary's D and R is
    /// recovered: the coefficients to a few hundred ε times the unknowns per column (the design
    /// is well conditioned), the table itself to round-off.
    #[test]
    fn exact_form_is_recovered_with_held_lags() {
        let (d, r) = lag_set();
        let primary = rfa_with(&d, &r, 0.0);
        let truth = rfa_with(&d, &r, 5.0);
        let table = table_of(&truth, &KS);
        let (got, fit) = fit_at_held_lags(&primary, &table, None, true).unwrap();
        // Unknowns per column: A1 and A2 of each row and one coefficient per state.
        let n_unk = 2 * 3 + 3;
        let tol = 1e3 * EPS * n_unk as f64;
        assert_eq!(got.a0, truth.a0, "A0 = Re Q(0) of the table, bit for bit");
        for (name, x, y) in [("A1", &got.a1, &truth.a1), ("A2", &got.a2, &truth.a2), ("E", &got.e, &truth.e)] {
            let e = rel(x, y);
            assert!(e <= tol, "{name}: relative error {e:.3e} > {tol:.3e}");
        }
        assert!(fit.max_k_error <= tol, "{} > {tol:.3e}", fit.max_k_error);
        assert!(fit.k_error[0].is_nan(), "k = 0 is not a fitted point");
        assert_eq!(got.d, primary.d);
        assert_eq!(got.r, primary.r);
        // Without A2 the same truth minus its A2 is recovered as well.
        let truth0 = Rfa { a2: DMatrix::zeros(3, 2), ..truth.clone() };
        let (got0, _) = fit_at_held_lags(&primary, &table_of(&truth0, &KS), None, false).unwrap();
        assert_eq!(got0.a2, DMatrix::zeros(3, 2));
        assert!(rel(&got0.e, &truth0.e) <= tol);
    }

    /// Held at its own table (same weights, A2 on), a Roger RFA is its own held-lag fit: its
    /// lag matrices are square and invertible here, so the column problem separates into
    /// Roger's element problems and E comes back as the stacked identities.
    #[test]
    fn roger_primary_is_reproduced_on_its_own_table() {
        // Data that Roger with these roots cannot fit exactly: a 3 × 3 model with other roots.
        let d = generic(3, 4, 1.1);
        let r = DVector::from_vec(vec![-0.08, -0.3, -0.9, -2.5]);
        let source = Rfa {
            a0: generic(3, 3, 2.0),
            a1: generic(3, 3, 3.0),
            a2: generic(3, 3, 4.0) * 0.05,
            d,
            r,
            e: generic(4, 3, 5.0),
            method: "source".into(),
        };
        let table = table_of(&source, &KS);
        let weights = vec![1.0, 2.0, 1.5, 1.0, 0.0, 1.0, 0.7, 0.5, 0.5, 0.3];
        let opts =
            FitOptions { weights: Some(weights.clone()), ..FitOptions::roger(LagRule::List(vec![0.2, 0.6, 1.4])) };
        let (primary, report) = fit(&table, &opts).unwrap();
        let (held, hfit) = fit_at_held_lags(&primary, &table, Some(&weights), true).unwrap();
        // Unknowns per element: A1, A2 and 3 lag terms; E is recovered through D_γ⁺, so its
        // error carries the condition of the lag matrices D_γ (3 × 3 blocks of D, one per root).
        let cond = (0..3)
            .map(|l| {
                let sv = primary.d.columns(3 * l, 3).into_owned().singular_values();
                sv.max() / sv.min()
            })
            .fold(1.0f64, f64::max);
        let tol = 1e3 * EPS * 5.0 * cond;
        assert_eq!(held.a0, primary.a0);
        for (name, x, y) in [("A1", &held.a1, &primary.a1), ("A2", &held.a2, &primary.a2), ("E", &held.e, &primary.e)] {
            let e = rel(x, y);
            assert!(e <= tol, "{name}: relative difference {e:.3e} > {tol:.3e}");
        }
        for (i, &k) in KS.iter().enumerate() {
            let e = rel_c(&held.eval_k(k), &primary.eval_k(k));
            assert!(e <= tol, "Q at k = {k}: {e:.3e}");
            if k > 0.0 && weights[i] > 0.0 {
                assert!((hfit.k_error[i] - report.k_error[i]).abs() <= tol, "k error at k = {k}");
            } else {
                assert!(hfit.k_error[i].is_nan(), "k = {k} is not fitted");
            }
        }
    }

    #[test]
    fn held_lag_fit_refuses_bad_input() {
        let (d, r) = lag_set();
        let primary = rfa_with(&d, &r, 0.0);
        let table = table_of(&primary, &KS);
        let short = vec![1.0; 3];
        assert!(matches!(
            fit_at_held_lags(&primary, &table, Some(&short), true),
            Err(RfaError::WeightCount { n_weights: 3, n_k: 10 })
        ));
        let mut bad = vec![1.0; KS.len()];
        bad[4] = f64::NAN;
        assert!(matches!(
            fit_at_held_lags(&primary, &table, Some(&bad), true),
            Err(RfaError::BadWeight { index: 4, .. })
        ));
        let narrow = table_of(
            &Rfa {
                a0: DMatrix::zeros(3, 1),
                a1: DMatrix::zeros(3, 1),
                a2: DMatrix::zeros(3, 1),
                e: DMatrix::zeros(3, 1),
                ..primary.clone()
            },
            &KS,
        );
        let err = fit_at_held_lags(&primary, &narrow, None, true).unwrap_err().to_string();
        assert!(err.contains("3×1") && err.contains("3×2"), "{err}");
        // 2 fitted k: 4 equations per element for A1, A2 and 3 lag terms.
        let few = table_of(&primary, &[0.0, 0.5, 1.0]);
        assert!(matches!(fit_at_held_lags(&primary, &few, None, true), Err(RfaError::Underdetermined { .. })));
    }

    #[test]
    fn tabulated_mach_is_bit_identical_and_the_family_is_sorted() {
        let (fam, rfas) = family();
        assert_eq!(fam.mach, vec![0.0, 0.5, 0.8]);
        let order = [1, 2, 0];
        for (i, &o) in order.iter().enumerate() {
            assert_bit_identical(&fam.rfa[i], &rfas[o]);
            assert_eq!(fam.bracket(fam.mach[i]).unwrap(), (i, i, 0.0));
            assert_bit_identical(&fam.at(fam.mach[i]).unwrap(), &rfas[o]);
        }
        // Within the tolerance at the ends: the end table.
        assert_bit_identical(&fam.at(0.8 + 0.5 * MACH_TOLERANCE).unwrap(), &rfas[0]);
        assert_bit_identical(&fam.at(-0.5 * MACH_TOLERANCE).unwrap(), &rfas[1]);
        // A family of one table: that RFA at any Mach.
        let one = MachFamily::new(vec![0.2], vec![rfas[0].clone()]).unwrap();
        assert_bit_identical(&one.at(0.9).unwrap(), &rfas[0]);
        assert_eq!(one.bracket(0.0).unwrap(), (0, 0, 0.0));
    }

    /// At the midpoint the coefficients are the means, to the rounding of (1 − t)x + t y
    /// (a few ε of the larger operand); D and R are shared.
    #[test]
    fn midpoint_is_mean_of_coefficients() {
        let (fam, _) = family();
        assert_eq!(fam.bracket(0.25).unwrap(), (0, 1, 0.5));
        let mid = fam.at(0.25).unwrap();
        let (a, b) = (&fam.rfa[0], &fam.rfa[1]);
        for (name, x, y, z) in [
            ("A0", &mid.a0, &a.a0, &b.a0),
            ("A1", &mid.a1, &a.a1, &b.a1),
            ("A2", &mid.a2, &a.a2, &b.a2),
            ("E", &mid.e, &a.e, &b.e),
        ] {
            for ((&v, &p), &q) in x.iter().zip(y.iter()).zip(z.iter()) {
                let tol = 4.0 * EPS * p.abs().max(q.abs());
                assert!((v - 0.5 * (p + q)).abs() <= tol, "{name}: {v} vs mean of {p}, {q}");
            }
        }
        assert_eq!(mid.d, a.d);
        assert_eq!(mid.r, a.r);
        let (i, j, t) = fam.bracket(0.62).unwrap();
        assert_eq!((i, j), (1, 2));
        assert!((t - 0.4).abs() <= 4.0 * EPS);
    }

    /// Q(p) is linear in A0, A1, A2 and E: the RFA interpolated in Mach evaluates to the
    /// interpolation of the two tables' fitted Q, to round-off.
    #[test]
    fn interpolated_rfa_evaluates_to_interpolated_tables() {
        let (fam, _) = family();
        let ks = &KS[..];
        let ta = table_of(&fam.rfa[1], ks);
        let tb = table_of(&fam.rfa[2], ks);
        let tol = 1e3 * EPS * (3 * 2) as f64;
        for mach in [0.5, 0.53, 0.65, 0.79, 0.8] {
            let at = fam.at(mach).unwrap();
            let ref_table = interpolate_tables(&ta, 0.5, &tb, 0.8, mach).unwrap();
            for (l, &k) in ks.iter().enumerate() {
                let e = rel_c(&at.eval_k(k), &ref_table.q[l]);
                assert!(e <= tol, "Mach {mach}, k = {k}: {e:.3e}");
            }
        }
        // Order of the two tables does not matter; at their own Mach they are copies.
        let ab = interpolate_tables(&ta, 0.5, &tb, 0.8, 0.6).unwrap();
        let ba = interpolate_tables(&tb, 0.8, &ta, 0.5, 0.6).unwrap();
        for (x, y) in ab.q.iter().zip(&ba.q) {
            assert!(rel_c(x, y) <= tol);
        }
        assert_eq!(interpolate_tables(&ta, 0.5, &tb, 0.8, 0.8).unwrap(), tb);
    }

    #[test]
    fn outside_range_and_nan_are_refused() {
        let (d, r) = lag_set();
        let fam = MachFamily::new(vec![0.0, 0.2], vec![rfa_with(&d, &r, 0.0), rfa_with(&d, &r, 1.0)]).unwrap();
        let err = fam.at(0.25).unwrap_err();
        assert_eq!(err, MachError::OutsideTables { mach: 0.25, min: 0.0, max: 0.2 });
        assert_eq!(err.to_string(), "Mach 0.25 is outside the tabulated Mach range 0 to 0.2 (no extrapolation)");
        assert!(matches!(fam.at(-0.01), Err(MachError::OutsideTables { .. })));
        assert!(matches!(fam.at(0.2 + 2.0 * MACH_TOLERANCE), Err(MachError::OutsideTables { .. })));
        assert!(matches!(fam.at(f64::NAN), Err(MachError::NonFiniteMach { .. })));
        assert!(matches!(fam.bracket(f64::INFINITY), Err(MachError::NonFiniteMach { .. })));
        let one = MachFamily::new(vec![0.2], vec![rfa_with(&d, &r, 0.0)]).unwrap();
        assert!(matches!(one.at(f64::NAN), Err(MachError::NonFiniteMach { .. })));
        // The tables: outside their Mach, NaN, different k lists, the same Mach twice.
        let ta = table_of(&fam.rfa[0], &KS);
        let tb = table_of(&fam.rfa[1], &KS);
        assert!(matches!(interpolate_tables(&ta, 0.0, &tb, 0.2, 0.3), Err(MachError::OutsideTables { .. })));
        assert!(matches!(interpolate_tables(&ta, 0.0, &tb, 0.2, f64::NAN), Err(MachError::NonFiniteMach { .. })));
        assert!(matches!(interpolate_tables(&ta, 0.2, &tb, 0.2, 0.2), Err(MachError::SameMach { .. })));
        let mut ks = KS;
        ks[3] = 0.11;
        let tc = table_of(&fam.rfa[1], &ks);
        let err = interpolate_tables(&ta, 0.0, &tc, 0.2, 0.1).unwrap_err().to_string();
        assert!(err.contains("index 3 (k = 0.1 vs k = 0.11)"), "{err}");
        let td = table_of(&fam.rfa[1], &KS[..7]);
        let err = interpolate_tables(&ta, 0.0, &td, 0.2, 0.1).unwrap_err().to_string();
        assert!(err.contains("index 7 (k = 1 vs no k)"), "{err}");
    }

    #[test]
    fn mismatched_families_are_refused() {
        let (d, r) = lag_set();
        let a = rfa_with(&d, &r, 0.0);
        let mut other_d = rfa_with(&d, &r, 1.0);
        other_d.d[(1, 2)] += 1e-3;
        let err = MachFamily::new(vec![0.0, 0.5], vec![a.clone(), other_d]).unwrap_err();
        assert_eq!(err, MachError::LagMismatch { mach: 0.5, matrix: "D", reference: 0.0 });
        assert!(err.to_string().starts_with("RFA at Mach 0.5: D differs from the one at Mach 0"), "{err}");
        let mut other_r = rfa_with(&d, &r, 1.0);
        other_r.r[0] = -0.16;
        assert_eq!(
            MachFamily::new(vec![0.5, 0.0], vec![a.clone(), other_r]).unwrap_err(),
            MachError::LagMismatch { mach: 0.5, matrix: "R", reference: 0.0 }
        );
        let mut wide = rfa_with(&d, &r, 1.0);
        wide.e = DMatrix::zeros(3, 3);
        let err = MachFamily::new(vec![0.0, 0.5], vec![a.clone(), wide]).unwrap_err();
        assert_eq!(err.to_string(), "RFA at Mach 0.5: E is 3×3, expected 3×2");
        let mut nan = rfa_with(&d, &r, 1.0);
        nan.a1[(0, 0)] = f64::NAN;
        assert_eq!(
            MachFamily::new(vec![0.0, 0.5], vec![a.clone(), nan]).unwrap_err(),
            MachError::NonFiniteCoefficient { mach: 0.5, matrix: "A1" }
        );
        assert_eq!(
            MachFamily::new(vec![0.3, 0.3], vec![a.clone(), a.clone()]).unwrap_err(),
            MachError::DuplicateMach { mach: 0.3 }
        );
        assert_eq!(MachFamily::new(vec![], vec![]).unwrap_err(), MachError::Empty);
        assert!(matches!(MachFamily::new(vec![0.0], vec![]), Err(MachError::CountMismatch { n_mach: 1, n_rfa: 0 })));
        assert!(matches!(MachFamily::new(vec![f64::NAN], vec![a]), Err(MachError::BadTabulatedMach { .. })));
    }

    /// The real two-Mach case: Mach 0.2 (the primary set) fitted with the default Roger fit, its
    /// lags held for Mach 0.0. The held-lag error at Mach 0.0 stays within a small factor of a
    /// free Roger fit of the Mach-0.0 table (the default roots follow k_max, equal for both
    /// tables), the held fit of Mach 0.2's own table reproduces the primary to round-off, and the
    /// same holds for a minimum-state lag set.
    #[test]
    fn bah_plane_mach_0_with_the_lags_of_mach_0_2() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/bah_plane");
        let loaded = crate::spec::load(&dir).unwrap();
        let mats = loaded.matrices.expect("bah_plane has structure and aero tables");
        let find = |mach: f64| mats.aero.iter().find(|t| t.mach == mach).expect("Mach table").table.clone();
        let (t02, t00) = (find(0.2), find(0.0));
        let opts = FitOptions::default();
        let (primary, rep02) = fit(&t02, &opts).unwrap();
        let (free00, rep00) = fit(&t00, &opts).unwrap();
        let max_fitted = |e: &[f64]| t00.k.iter().zip(e).filter(|(k, _)| **k > 0.0).fold(0.0f64, |a, (_, &e)| a.max(e));
        let free_err = max_fitted(&rep00.k_error);
        let (held00, hfit00) = fit_at_held_lags(&primary, &t00, None, true).unwrap();
        let (held02, hfit02) = fit_at_held_lags(&primary, &t02, None, true).unwrap();
        eprintln!(
            "bah_plane: Mach 0.2 Roger max k error {:.4e}; Mach 0.0 held lags {:.4e}, free Roger {:.4e} \
             (ratio {:.3}); Mach 0.2 own table held {:.4e}",
            max_fitted(&rep02.k_error),
            hfit00.max_k_error,
            free_err,
            hfit00.max_k_error / free_err,
            hfit02.max_k_error
        );
        assert!(hfit00.max_k_error <= 3.0 * free_err, "held {} vs free {free_err}", hfit00.max_k_error);
        assert_eq!(held00.n_lag_states(), free00.n_lag_states());
        // Own table: the Q of the held fit is the primary's, relative to the table's size.
        let n = t02.n_rows() * t02.n_cols();
        let tol = 1e3 * EPS * n as f64;
        for (l, &k) in t02.k.iter().enumerate() {
            let d = (held02.eval_k(k) - primary.eval_k(k)).norm() / t02.q[l].norm();
            assert!(d <= tol, "Mach 0.2 held vs primary at k = {k}: {d:.3e} > {tol:.3e}");
        }
        // The family of the two and its interpolation at Mach 0.1 against the interpolated fits.
        let fam = MachFamily::new(vec![0.2, 0.0], vec![primary.clone(), held00.clone()]).unwrap();
        assert_eq!(fam.bracket(0.1).unwrap().0, 0);
        let mid = fam.at(0.1).unwrap();
        let fitted = |r: &Rfa| GafTable { k: t00.k.clone(), q: t00.k.iter().map(|&k| r.eval_k(k)).collect() };
        let reference = interpolate_tables(&fitted(&held00), 0.0, &fitted(&primary), 0.2, 0.1).unwrap();
        for (l, &k) in t00.k.iter().enumerate() {
            let d = rel_c(&mid.eval_k(k), &reference.q[l]);
            assert!(d <= tol, "Mach 0.1 at k = {k}: {d:.3e}");
        }
        assert!(matches!(fam.at(0.25), Err(MachError::OutsideTables { .. })));
        // Minimum-state: there holding D is a real constraint (Roger's lag matrices span the
        // rows, so a held Roger lag set only fixes the roots and equals a free Roger fit).
        let ms = FitOptions::minimum_state(6);
        let (ms02, _) = fit(&t02, &ms).unwrap();
        let (_, ms_rep00) = fit(&t00, &ms).unwrap();
        let ms_free = max_fitted(&ms_rep00.k_error);
        let (_, ms_held) = fit_at_held_lags(&ms02, &t00, None, true).unwrap();
        eprintln!(
            "bah_plane minimum-state (6 states): Mach 0.0 held lags of Mach 0.2 {:.4e}, free {:.4e} (ratio {:.3})",
            ms_held.max_k_error,
            ms_free,
            ms_held.max_k_error / ms_free
        );
        assert!(ms_held.max_k_error <= 3.0 * ms_free, "held {} vs free {ms_free}", ms_held.max_k_error);
    }
}
