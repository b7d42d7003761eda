//! Columns added to a fitted RFA with its lag states held fixed: the gust columns Q_hG.
//!
//! Karpel's treatment of gust (and other late) columns, which ZAERO follows: once the
//! structural and control columns are fitted, D and R (the lag roots) are kept and each added
//! column j gets its own A0_j = Q_j(0), A1_j and E(:, j) by one linear least-squares problem,
//!
//! ```text
//! Q_ij(ik) − A0_ij = ik A1_ij + Σ_a D_ia · ik/(ik + γ_a) · E_aj      (every row i, every fitted k)
//! Re:  Re Q − A0 =          Σ_a D_ia k²/(k²+γ_a²) E_aj
//! Im:  Im Q      = k A1_ij + Σ_a D_ia kγ_a/(k²+γ_a²) E_aj
//! ```
//!
//! with A2_j = 0: the plant drives a gust column with the gust angle and its rate (a gust
//! filter or a 1-cos profile held piecewise linear over a step has no acceleration to give), so
//! the column must not need one. The lag roots are shared: the added column adds **no** lag
//! states, whatever the fit (Roger's D spans each root's lag matrices, minimum-state's D its
//! states). Rows are normalised by max_k |Q_ij| (floored like [`super::FitOptions::zero_floor`]),
//! the per-k weights are the main fit's. Without lags (quasi-steady) only A1 is fitted.
//!
//! The same fit, with A2 as a further unknown per row, gives the RFA of another Mach table with
//! the lag states of the primary fit held ([`super::mach::fit_at_held_lags`]).

use nalgebra::{Complex, DMatrix};

use super::lsq::lstsq;
use super::{table, GafTable, Rfa, RfaError};

/// Added columns' coefficients (n_rows × n_added for A0/A1, n_a × n_added for E).
#[derive(Debug, Clone)]
pub struct AddedColumns {
    pub a0: DMatrix<f64>,
    pub a1: DMatrix<f64>,
    pub e: DMatrix<f64>,
    /// Max over fitted k of ‖Q_fit − Q‖_F / ‖Q‖_F over the added columns.
    pub max_k_error: f64,
    /// Same, per tabulated k (NaN where the weight is 0 or k = 0).
    pub k_error: Vec<f64>,
}

/// Fits the columns of `table` (same rows and k as the table of `rfa`) with `rfa`'s D and R
/// fixed; `weights` are per tabulated k (None: 1 for every k > 0).
pub fn fit_added_columns(rfa: &Rfa, table: &GafTable, weights: Option<&[f64]>) -> Result<AddedColumns, RfaError> {
    let held = fit_columns_held(rfa, table, weights, false)?;
    Ok(AddedColumns { a0: held.a0, a1: held.a1, e: held.e, max_k_error: held.max_k_error, k_error: held.k_error })
}

/// Coefficients of columns fitted with D and R held (n_rows × n_cols for A0/A1/A2, n_a × n_cols
/// for E) and their fit error, as in [`AddedColumns`].
pub(super) struct HeldColumns {
    pub a0: DMatrix<f64>,
    pub a1: DMatrix<f64>,
    /// Zero unless A2 was fitted.
    pub a2: DMatrix<f64>,
    pub e: DMatrix<f64>,
    pub max_k_error: f64,
    pub k_error: Vec<f64>,
}

/// The column fit shared by [`fit_added_columns`] (`fit_a2 = false`) and the Mach tables' fit
/// with held lags (`super::mach`): every column of `table` gets A0 = Q(0), A1, E(:, j) and, if
/// `fit_a2`, A2 (unknowns per column: A1 of each row, then A2 of each row, then the lag
/// coefficients), by one row-normalised, per-k weighted linear least-squares problem with
/// `rfa`'s D and R fixed.
pub(super) fn fit_columns_held(
    rfa: &Rfa,
    table: &GafTable,
    weights: Option<&[f64]>,
    fit_a2: bool,
) -> Result<HeldColumns, RfaError> {
    table.validate()?;
    let (m, nadd) = (table.n_rows(), table.n_cols());
    if rfa.a0.nrows() != m {
        return Err(RfaError::InvalidOption {
            name: "added columns",
            message: format!("table has {m} rows, the fitted RFA {}", rfa.a0.nrows()),
        });
    }
    let nk = table.k.len();
    let w: Vec<f64> = match weights {
        Some(w) if w.len() == nk => w.to_vec(),
        Some(w) => return Err(RfaError::WeightCount { n_weights: w.len(), n_k: nk }),
        None => vec![1.0; nk],
    };
    let pos: Vec<usize> = (0..nk).filter(|&i| table.k[i] > 0.0 && w[i] > 0.0).collect();
    let (a0, _) = table::q0_of_valid(table);
    let na = rfa.r.len();
    let gamma: Vec<f64> = rfa.r.iter().map(|r| -r).collect();
    // The lag directions, root by root: states sharing a root γ reach the rows only through
    // the column space of their D columns (Roger has one state per root and column, so D_γ is
    // m × n_cols and rank ≤ m). An orthonormal basis U_γ of that space (SVD, relative cut-off
    // 1e-12) makes the design well posed; E_γ = V_γ Σ_γ⁻¹ c_γ is the minimum-norm E giving the
    // fitted lag forces U_γ c_γ.
    let mut groups: Vec<(f64, Vec<usize>)> = Vec::new();
    for (a, &g) in gamma.iter().enumerate() {
        match groups.iter_mut().find(|(gg, _)| *gg == g) {
            Some((_, v)) => v.push(a),
            None => groups.push((g, vec![a])),
        }
    }
    struct Basis {
        gamma: f64,
        states: Vec<usize>,
        u: DMatrix<f64>,
        /// V Σ⁻¹ (n_states × rank).
        back: DMatrix<f64>,
    }
    let mut bases: Vec<Basis> = Vec::with_capacity(groups.len());
    for (g, states) in groups {
        let dg = DMatrix::from_fn(m, states.len(), |i, c| rfa.d[(i, states[c])]);
        let svd = dg.svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else { continue };
        let smax = svd.singular_values.iter().copied().fold(0.0f64, f64::max);
        let keep: Vec<usize> =
            (0..svd.singular_values.len()).filter(|&r| smax > 0.0 && svd.singular_values[r] > 1e-12 * smax).collect();
        if keep.is_empty() {
            continue;
        }
        let u = DMatrix::from_fn(m, keep.len(), |i, c| u[(i, keep[c])]);
        let back =
            DMatrix::from_fn(states.len(), keep.len(), |sidx, c| vt[(keep[c], sidx)] / svd.singular_values[keep[c]]);
        bases.push(Basis { gamma: g, states, u, back });
    }
    let n_lagdir: usize = bases.iter().map(|b| b.u.ncols()).sum();
    let mut a1 = DMatrix::zeros(m, nadd);
    let mut a2 = DMatrix::zeros(m, nadd);
    let mut e = DMatrix::zeros(na, nadd);
    let qmax = table.q.iter().flat_map(|q| q.iter()).fold(0.0f64, |a, z| a.max(z.norm()));
    for j in 0..nadd {
        // Row normalisers of this column: 1 / max_k |Q_ij|, floored at 1e-6 of the column's
        // largest entry, so rows that are (round-off) zero are fitted to stay near zero instead
        // of being left free for the lag terms.
        let cmax = table.q.iter().fold(0.0f64, |a, q| (0..m).fold(a, |a, i| a.max(q[(i, j)].norm())));
        if cmax <= 1e-300 * qmax.max(1.0) || cmax == 0.0 || pos.is_empty() {
            continue;
        }
        let norm: Vec<f64> = (0..m)
            .map(|i| 1.0 / table.q.iter().fold(0.0f64, |a, q| a.max(q[(i, j)].norm())).max(1e-6 * cmax))
            .collect();
        let rows: Vec<usize> = (0..m).collect();
        // Unknowns: A1 of each used row, then A2 of each used row (if fitted), then the lag
        // coefficients c_γ.
        let n_a2 = if fit_a2 { rows.len() } else { 0 };
        let nu = rows.len() + n_a2 + n_lagdir;
        let neq = 2 * pos.len() * rows.len();
        let mut design = DMatrix::zeros(neq, nu);
        let mut rhs = DMatrix::zeros(neq, 1);
        let mut r = 0;
        for &ik in &pos {
            let (k, wk) = (table.k[ik], w[ik]);
            for (ri, &i) in rows.iter().enumerate() {
                let s = wk * norm[i];
                let z = table.q[ik][(i, j)];
                rhs[(r, 0)] = s * (z.re - a0[(i, j)]);
                rhs[(r + 1, 0)] = s * z.im;
                design[(r + 1, ri)] = s * k;
                if fit_a2 {
                    design[(r, rows.len() + ri)] = -s * k * k;
                }
                let mut col = rows.len() + n_a2;
                for b in &bases {
                    let den = k * k + b.gamma * b.gamma;
                    for c in 0..b.u.ncols() {
                        design[(r, col)] = s * b.u[(i, c)] * k * k / den;
                        design[(r + 1, col)] = s * b.u[(i, c)] * k * b.gamma / den;
                        col += 1;
                    }
                }
                r += 2;
            }
        }
        let x = lstsq(&design, &rhs);
        for (ri, &i) in rows.iter().enumerate() {
            a1[(i, j)] = x[(ri, 0)];
            if fit_a2 {
                a2[(i, j)] = x[(rows.len() + ri, 0)];
            }
        }
        let mut col = rows.len() + n_a2;
        for b in &bases {
            let cvec = DMatrix::from_fn(b.u.ncols(), 1, |c, _| x[(col + c, 0)]);
            let eg = &b.back * cvec;
            for (sidx, &a) in b.states.iter().enumerate() {
                e[(a, j)] = eg[(sidx, 0)];
            }
            col += b.u.ncols();
        }
    }
    // Fit error per k over the fitted columns.
    let mut k_error = vec![f64::NAN; nk];
    let mut max_k_error = 0.0f64;
    for &ik in &pos {
        let k = table.k[ik];
        let p = Complex::new(0.0, k);
        let mut num = 0.0;
        let mut den = 0.0;
        for j in 0..nadd {
            for i in 0..m {
                let mut f = Complex::new(a0[(i, j)], k * a1[(i, j)]);
                if fit_a2 {
                    f.re -= k * k * a2[(i, j)];
                }
                for a in 0..na {
                    f += p / (p + gamma[a]) * rfa.d[(i, a)] * e[(a, j)];
                }
                let q = table.q[ik][(i, j)];
                num += (f - q).norm_sqr();
                den += q.norm_sqr();
            }
        }
        let err = if den > 0.0 { (num / den).sqrt() } else { 0.0 };
        k_error[ik] = err;
        max_k_error = max_k_error.max(err);
    }
    Ok(HeldColumns { a0, a1, a2, e, max_k_error, k_error })
}

impl Rfa {
    /// This RFA with `added` appended as further columns (A2 = 0 there; no new lag states).
    pub fn with_added_columns(&self, added: &AddedColumns) -> Rfa {
        let hcat = |a: &DMatrix<f64>, b: &DMatrix<f64>| {
            let mut m = DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
            m.view_mut((0, 0), a.shape()).copy_from(a);
            m.view_mut((0, a.ncols()), b.shape()).copy_from(b);
            m
        };
        let nadd = added.a0.ncols();
        Rfa {
            a0: hcat(&self.a0, &added.a0),
            a1: hcat(&self.a1, &added.a1),
            a2: hcat(&self.a2, &DMatrix::zeros(self.a2.nrows(), nadd)),
            d: self.d.clone(),
            r: self.r.clone(),
            e: hcat(&self.e, &added.e),
            method: self.method.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// A column that is exactly of the form A0 + A1 p + D(pI − R)⁻¹E p with the RFA's own D
    /// and R is recovered to round-off.
    #[test]
    fn an_added_column_of_exact_form_is_recovered() {
        let d = DMatrix::from_row_slice(3, 2, &[1.0, 0.5, -0.3, 2.0, 0.7, -1.1]);
        let r = DVector::from_vec(vec![-0.2, -0.9]);
        let rfa = Rfa {
            a0: DMatrix::zeros(3, 1),
            a1: DMatrix::zeros(3, 1),
            a2: DMatrix::zeros(3, 1),
            d: d.clone(),
            r: r.clone(),
            e: DMatrix::zeros(2, 1),
            method: "test".into(),
        };
        let a0 = DMatrix::from_row_slice(3, 1, &[1.0, -2.0, 0.5]);
        let a1 = DMatrix::from_row_slice(3, 1, &[0.3, 0.1, -0.7]);
        let e = DMatrix::from_row_slice(2, 1, &[0.8, -0.4]);
        let ks = [0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2];
        let q = ks
            .iter()
            .map(|&k| {
                let p = Complex::new(0.0, k);
                DMatrix::from_fn(3, 1, |i, _| {
                    let mut z = Complex::new(a0[(i, 0)], k * a1[(i, 0)]);
                    for a in 0..2 {
                        z += p / (p - r[a]) * d[(i, a)] * e[(a, 0)];
                    }
                    z
                })
            })
            .collect();
        let t = GafTable { k: ks.to_vec(), q };
        let got = fit_added_columns(&rfa, &t, None).unwrap();
        let scale = 2.0;
        for i in 0..3 {
            assert!((got.a0[(i, 0)] - a0[(i, 0)]).abs() <= 1e-14 * scale);
            assert!((got.a1[(i, 0)] - a1[(i, 0)]).abs() <= 1e-11 * scale, "A1 {i}");
        }
        for a in 0..2 {
            assert!((got.e[(a, 0)] - e[(a, 0)]).abs() <= 1e-11 * scale, "E {a}");
        }
        assert!(got.max_k_error < 1e-12, "{}", got.max_k_error);
        let merged = rfa.with_added_columns(&got);
        assert_eq!(merged.a0.ncols(), 2);
        assert_eq!(merged.r.len(), 2, "no new lag states");
    }
}
