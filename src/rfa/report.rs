//! Fit-quality report (per element, per k, worst entries, min-state history, warnings) and the
//! Argand data series for a plotter.
//!
//! All errors are computed from [`Rfa::eval`] at the tabulated k (every k of the table, also
//! k = 0 and zero-weight k), so "Q_fit(ik) vs Q(ik) within the reported error" holds by
//! construction. Element errors are relative to the element normaliser N_ij = max_k |Q_ij(ik)|
//! (floored as in the fit, see [`FitOptions::zero_floor`](super::FitOptions::zero_floor)); for
//! elements of an all-zero row or column (N_ij = 0) the absolute error is reported.

use super::table::Prep;
use super::{GafTable, Rfa};
use nalgebra::Complex;
use serde::Serialize;
use std::fmt::Write as _;

/// One (element, k) error.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorstEntry {
    pub row: usize,
    pub col: usize,
    pub k_index: usize,
    pub k: f64,
    /// |Q_fit − Q| / N_ij.
    pub error: f64,
    /// Tabulated Q_ij(ik) as (re, im).
    pub data: (f64, f64),
    /// Fitted Q_ij(ik) as (re, im).
    pub fit: (f64, f64),
}

/// Quality of an RFA fit. Serialises to JSON with serde (see [`FitReport::to_json`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    /// "roger" or "minimum-state".
    pub method: String,
    pub n_rows: usize,
    pub n_cols: usize,
    /// The lag roots γ used (> 0).
    pub lag_roots: Vec<f64>,
    pub n_lag_states: usize,
    /// The tabulated k.
    pub k: Vec<f64>,
    /// Where A0 = Q(0) came from.
    pub a0_source: String,
    /// Rows with A1 fixed from Im Q/k, and the k used.
    pub slope_rows: Vec<usize>,
    pub slope_k: Option<f64>,
    /// N_ij = max_k |Q_ij(ik)| (floored), row-major `[row][col]`.
    pub element_norm: Vec<Vec<f64>>,
    /// max_k |Q_fit,ij(ik) − Q_ij(ik)| / N_ij, row-major `[row][col]`.
    pub element_error: Vec<Vec<f64>>,
    /// ‖Q_fit(ik) − Q(ik)‖_F / ‖Q(ik)‖_F per tabulated k (absolute if ‖Q(ik)‖ = 0).
    pub k_error: Vec<f64>,
    /// The 10 largest |Q_fit − Q|/N_ij over all (i, j, k), largest first.
    pub worst: Vec<WorstEntry>,
    /// Largest element error (= max of `element_error`).
    pub max_error: f64,
    /// sqrt(mean over (i, j, k) of (|Q_fit − Q|/N_ij)²), elements with N_ij > 0.
    pub rms_error: f64,
    /// Minimum-state: normalised weighted rms error after the initial E solve (entry 0) and after
    /// each iteration (entry i). Empty for Roger.
    pub history: Vec<f64>,
    pub converged: bool,
    /// 2-norm condition number of the column-equilibrated LSQ design (Roger: the per-element
    /// design; minimum-state: the projected lag basis).
    pub design_condition: f64,
    pub warnings: Vec<String>,
    /// Set by [`fit_optimised_lags`](super::fit_optimised_lags).
    pub lag_optimisation: Option<super::LagOptimisationReport>,
}

pub(crate) fn build(
    table: &GafTable,
    prep: &Prep,
    rfa: &Rfa,
    history: Vec<f64>,
    converged: bool,
    cond: f64,
    warnings: Vec<String>,
) -> FitReport {
    let (m, n) = (prep.m, prep.n);
    let mut element_error = vec![vec![0.0f64; n]; m];
    let mut k_error = Vec::with_capacity(table.k.len());
    let mut all: Vec<WorstEntry> = Vec::new();
    let (mut sum2, mut cnt) = (0.0, 0usize);
    for (kidx, (&k, q)) in table.k.iter().zip(&table.q).enumerate() {
        let fitq = rfa.eval(Complex::new(0.0, k));
        let (mut dn, mut qn) = (0.0, 0.0);
        for i in 0..m {
            for j in 0..n {
                let diff = (fitq[(i, j)] - q[(i, j)]).norm();
                dn += diff * diff;
                qn += q[(i, j)].norm_sqr();
                let nij = prep.norm[(i, j)];
                let err = if nij > 0.0 { diff / nij } else { diff };
                if nij > 0.0 {
                    sum2 += err * err;
                    cnt += 1;
                }
                if err > element_error[i][j] {
                    element_error[i][j] = err;
                }
                all.push(WorstEntry {
                    row: i,
                    col: j,
                    k_index: kidx,
                    k,
                    error: err,
                    data: (q[(i, j)].re, q[(i, j)].im),
                    fit: (fitq[(i, j)].re, fitq[(i, j)].im),
                });
            }
        }
        k_error.push(if qn > 0.0 { (dn / qn).sqrt() } else { dn.sqrt() });
    }
    all.sort_by(|a, b| b.error.total_cmp(&a.error));
    all.truncate(10);
    let max_error = element_error.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
    FitReport {
        method: rfa.method.clone(),
        n_rows: m,
        n_cols: n,
        lag_roots: prep.gamma.clone(),
        n_lag_states: rfa.n_lag_states(),
        k: table.k.clone(),
        a0_source: prep.a0_source.clone(),
        slope_rows: (0..m).filter(|&i| prep.a1_fixed[i]).collect(),
        slope_k: prep.slope_k,
        element_norm: (0..m).map(|i| (0..n).map(|j| prep.norm[(i, j)]).collect()).collect(),
        element_error,
        k_error,
        worst: all,
        max_error,
        rms_error: if cnt > 0 { (sum2 / cnt as f64).sqrt() } else { 0.0 },
        history,
        converged,
        design_condition: cond,
        warnings,
        lag_optimisation: None,
    }
}

fn name(names: &[String], i: usize, expected: usize) -> String {
    if names.len() == expected {
        names[i].clone()
    } else {
        format!("{i}")
    }
}

impl FitReport {
    /// JSON form (serde_json, pretty).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("FitReport serialises")
    }

    /// Readable text tables. Names are used when their counts match the table, indices otherwise.
    pub fn to_text(&self, row_names: &[String], col_names: &[String]) -> String {
        let mut s = String::new();
        let rn = |i: usize| name(row_names, i, self.n_rows);
        let cn = |j: usize| name(col_names, j, self.n_cols);
        let _ = writeln!(
            s,
            "RFA fit report: {} ({}×{}), {} lag roots, {} lag states",
            self.method,
            self.n_rows,
            self.n_cols,
            self.lag_roots.len(),
            self.n_lag_states
        );
        let g: Vec<String> = self.lag_roots.iter().map(|g| format!("{g:.6}")).collect();
        let _ = writeln!(s, "  lag roots γ: [{}]", g.join(", "));
        let _ = writeln!(s, "  A0 = Q(0): {}", self.a0_source);
        if let Some(k) = self.slope_k {
            let rows: Vec<String> = self.slope_rows.iter().map(|&i| rn(i)).collect();
            let _ = writeln!(s, "  A1 fixed from Im Q/k at k = {k} for rows [{}]", rows.join(", "));
        }
        let _ = writeln!(
            s,
            "  max element error {:.3e}, rms {:.3e}, design condition {:.3e}",
            self.max_error, self.rms_error, self.design_condition
        );
        let _ = writeln!(s, "\nPer-k error ‖Q_fit − Q‖_F / ‖Q‖_F:");
        let _ = writeln!(s, "  {:>4} {:>10} {:>10}", "idx", "k", "error");
        for (i, (k, e)) in self.k.iter().zip(&self.k_error).enumerate() {
            let _ = writeln!(s, "  {i:>4} {k:>10.5} {e:>10.3e}");
        }
        let _ = writeln!(s, "\nElement error max_k |Q_fit − Q| / max_k |Q| (rows × columns):");
        let w = 9;
        let rw = (0..self.n_rows).map(|i| rn(i).chars().count()).max().unwrap_or(1).max(3);
        let _ = write!(s, "  {:<rw$}", "");
        for j in 0..self.n_cols {
            let c: String = cn(j).chars().take(w - 1).collect();
            let _ = write!(s, " {c:>w$}");
        }
        s.push('\n');
        for i in 0..self.n_rows {
            let _ = write!(s, "  {:<rw$}", rn(i));
            for j in 0..self.n_cols {
                let _ = write!(s, " {:>w$.2e}", self.element_error[i][j]);
            }
            s.push('\n');
        }
        let _ = writeln!(s, "\nWorst entries:");
        let _ = writeln!(
            s,
            "  {:<12} {:<14} {:>9} {:>10}  {:>26}  {:>26}",
            "row", "col", "k", "error", "data (re, im)", "fit (re, im)"
        );
        for e in &self.worst {
            let _ = writeln!(
                s,
                "  {:<12} {:<14} {:>9.4} {:>10.3e}  ({:>11.4e}, {:>11.4e})  ({:>11.4e}, {:>11.4e})",
                rn(e.row),
                cn(e.col),
                e.k,
                e.error,
                e.data.0,
                e.data.1,
                e.fit.0,
                e.fit.1
            );
        }
        if !self.history.is_empty() {
            let _ = writeln!(
                s,
                "\nMinimum-state history (normalised rms; {}):",
                if self.converged { "converged" } else { "not converged" }
            );
            let stride = (self.history.len() / 20).max(1);
            for (it, h) in self.history.iter().enumerate() {
                if it % stride == 0 || it + 1 == self.history.len() {
                    let _ = writeln!(s, "  {it:>5} {h:>12.5e}");
                }
            }
        }
        if let Some(lo) = &self.lag_optimisation {
            let g: Vec<String> = lo.initial_roots.iter().map(|g| format!("{g:.6}")).collect();
            let _ = writeln!(
                s,
                "\nLag roots optimised (Nelder–Mead on ln γ, {} fits, {}): objective {:.4e} -> {:.4e}, \
                 from γ = [{}]",
                lo.evaluations,
                if lo.converged { "converged" } else { "not converged" },
                lo.initial_objective,
                lo.final_objective,
                g.join(", ")
            );
        }
        if !self.warnings.is_empty() {
            let _ = writeln!(s, "\nWarnings:");
            for wn in &self.warnings {
                let _ = writeln!(s, "  - {wn}");
            }
        }
        s
    }
}

/// ‖Q_fit(ik) − Q_tab(ik)‖_F / ‖Q_tab(ik)‖_F at a reduced frequency between the tabulated ones,
/// with the table interpolated linearly in k (Re and Im), as the p-k method on the table reads
/// it: the fit error where a root actually sits (e.g. at a flutter crossing's k = ωb/V). `None`
/// outside [k_first, k_last] of the table (no tabulated data to compare with) or when the model
/// and table sizes differ.
pub fn k_error_interpolated(table: &GafTable, rfa: &Rfa, k: f64) -> Option<f64> {
    let (ks, qs) = (&table.k, &table.q);
    let (first, last) = (*ks.first()?, *ks.last()?);
    if !(k.is_finite() && k >= first && k <= last) || rfa.n_rows() != table.n_rows() || rfa.n_cols() != table.n_cols() {
        return None;
    }
    let i = ks.partition_point(|&x| x <= k).saturating_sub(1).min(ks.len().saturating_sub(2));
    let t = if ks.len() > 1 { (k - ks[i]) / (ks[i + 1] - ks[i]) } else { 0.0 };
    let j = (i + 1).min(ks.len() - 1);
    let fit = rfa.eval(Complex::new(0.0, k));
    let (mut dn, mut qn) = (0.0, 0.0);
    for r in 0..table.n_rows() {
        for c in 0..table.n_cols() {
            let q = qs[i][(r, c)] * (1.0 - t) + qs[j][(r, c)] * t;
            dn += (fit[(r, c)] - q).norm_sqr();
            qn += q.norm_sqr();
        }
    }
    Some(if qn > 0.0 { (dn / qn).sqrt() } else { dn.sqrt() })
}

/// (tabulated points, dense fitted curve) of [`argand_series`], each point (Re, Im).
pub type ArgandSeries = (Vec<(f64, f64)>, Vec<(f64, f64)>);

/// Data and fit for an Argand (Re–Im) plot of element (i, j): the tabulated Q_ij(ik) at every
/// tabulated k, and the fitted Q_ij(ik) at `n_dense` k uniformly spaced on [0, k_max].
///
/// # Panics
/// If (i, j) is outside the table or the model sizes differ from the table.
pub fn argand_series(table: &GafTable, rfa: &Rfa, i: usize, j: usize, n_dense: usize) -> ArgandSeries {
    assert!(
        i < table.n_rows() && j < table.n_cols(),
        "argand_series: element ({i},{j}) outside the {}×{} table",
        table.n_rows(),
        table.n_cols()
    );
    assert!(
        rfa.n_rows() == table.n_rows() && rfa.n_cols() == table.n_cols(),
        "argand_series: model is {}×{}, table {}×{}",
        rfa.n_rows(),
        rfa.n_cols(),
        table.n_rows(),
        table.n_cols()
    );
    let data = table.q.iter().map(|q| (q[(i, j)].re, q[(i, j)].im)).collect();
    let kmax = table.k_max();
    let dense = (0..n_dense)
        .map(|l| {
            let k = if n_dense > 1 { kmax * l as f64 / (n_dense - 1) as f64 } else { 0.0 };
            let z = rfa.eval_element(Complex::new(0.0, k), i, j);
            (z.re, z.im)
        })
        .collect();
    (data, dense)
}
