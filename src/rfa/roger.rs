//! Roger's RFA: per-element linear least squares, one lag matrix A_{2+l} per root γ_l.
//!
//! For element (i,j) the unknowns are [A1_ij (unless its row is slope-constrained),
//! A2_ij (if used), A_{3,ij} … A_{2+n,ij}], and the (k-weighted) equations at every fitted k > 0
//! are the real/imaginary split of the paper's Eq. 3 with A0 fixed:
//!
//! ```text
//! Re Q − A0        = −k² A2 + Σ_l k²/(k²+γ_l²) A_{2+l}
//! Im Q             =  k A1  + Σ_l kγ_l/(k²+γ_l²) A_{2+l}          (A1 free)
//! Im Q − k S       =        − Σ_l k³/(γ_l (k²+γ_l²)) A_{2+l}      (slope fixed)
//! ```
//!
//! where a slope-fixed row has its total low-frequency slope A1 + Σ_l A_{2+l}/γ_l = S (the
//! table's Im Q/k at the smallest k), so A1 = S − Σ_l A_{2+l}/γ_l is recovered afterwards.
//!
//! All elements share the design matrix (two variants: A1 free or fixed), so each variant is
//! one QR with many right-hand sides. Per-element normalisation scales an element's equations
//! uniformly and therefore does not change its solution.

use super::lsq::{condition, lstsq, small_lstsq};
use super::table::Prep;
use super::Rfa;
use nalgebra::{DMatrix, DVector};

/// Roger coefficients for the prepared problem with the given lag basis: returns
/// (A1, A2, lag matrices, condition of the design).
pub(crate) fn solve_elements(prep: &Prep) -> (DMatrix<f64>, DMatrix<f64>, Vec<DMatrix<f64>>, f64) {
    let (m, n) = (prep.m, prep.n);
    let nl = prep.gamma.len();
    let rows = 2 * prep.pos.len();
    let mut a1 = prep.a1_fix.clone();
    let mut a2 = DMatrix::zeros(m, n);
    let mut lags = vec![DMatrix::zeros(m, n); nl];
    let mut cond: f64 = 1.0;
    for a1_free in [true, false] {
        let elems: Vec<(usize, usize)> =
            (0..m).filter(|&i| prep.a1_fixed[i] != a1_free).flat_map(|i| (0..n).map(move |j| (i, j))).collect();
        if elems.is_empty() {
            continue;
        }
        let loc = prep.local_basis(a1_free);
        let lag = prep.lag_basis_for(!a1_free);
        let nloc = loc.len();
        let design = DMatrix::from_fn(rows, nloc + nl, |r, c| if c < nloc { loc[c][r] } else { lag[(r, c - nloc)] });
        cond = cond.max(condition(&design));
        let mut rhs = DMatrix::zeros(rows, elems.len());
        for (c, &(i, j)) in elems.iter().enumerate() {
            let t = prep.target(i, j);
            rhs.column_mut(c).copy_from_slice(&t);
        }
        let x = match &prep.pointw {
            None => lstsq(&design, &rhs),
            // Per-element weights: each element its own weighted design (row r belongs to
            // fitted point r / 2).
            Some(pw) => {
                let nu = design.ncols();
                let mut x = DMatrix::zeros(nu, elems.len());
                // every entry of both is written for each element
                let mut a = vec![0.0; rows * nu];
                let mut b = vec![0.0; rows];
                for (c, &(i, j)) in elems.iter().enumerate() {
                    for r in 0..rows {
                        let w = pw[r / 2][(i, j)];
                        b[r] = w * rhs[(r, c)];
                        for u in 0..nu {
                            a[u * rows + r] = w * design[(r, u)];
                        }
                    }
                    let sol = small_lstsq(&mut a, rows, nu, &mut b, None);
                    for u in 0..nu {
                        x[(u, c)] = sol[u];
                    }
                }
                x
            }
        };
        for (c, &(i, j)) in elems.iter().enumerate() {
            let mut r = 0;
            if a1_free {
                a1[(i, j)] = x[(r, c)];
                r += 1;
            }
            if prep.use_a2 {
                a2[(i, j)] = x[(r, c)];
                r += 1;
            }
            for (l, al) in lags.iter_mut().enumerate() {
                al[(i, j)] = x[(r + l, c)];
            }
            if !a1_free {
                a1[(i, j)] = prep.a1_of_fixed(i, j, (0..nl).map(|l| (x[(r + l, c)], prep.gamma[l])));
            }
        }
    }
    (a1, a2, lags, cond)
}

/// Roger fit in the D (pI − R)⁻¹ E form: n_a = n_lags·n_cols, R = −γ_l repeated n_cols times,
/// E = stacked identities, D = [A_3 … A_{2+n_lags}].
pub(crate) fn fit(prep: &Prep) -> (Rfa, f64) {
    let (m, n) = (prep.m, prep.n);
    let (a1, a2, lags, cond) = solve_elements(prep);
    let nl = lags.len();
    let na = nl * n;
    let mut d = DMatrix::zeros(m, na);
    let mut e = DMatrix::zeros(na, n);
    let mut r = DVector::zeros(na);
    for (l, al) in lags.iter().enumerate() {
        d.view_mut((0, l * n), (m, n)).copy_from(al);
        for j in 0..n {
            e[(l * n + j, j)] = 1.0;
            r[l * n + j] = -prep.gamma[l];
        }
    }
    (Rfa { a0: prep.a0.clone(), a1, a2, d, r, e, method: "roger".into() }, cond)
}
