//! Dense linear least squares behind a thin wrapper (faer 0.24 Householder QR, `Par::Seq`).
//!
//! The columns of the design are equilibrated to unit 2-norm first (zero columns are left
//! alone). If the R factor shows numerical rank deficiency (|R_ii| ≤ 1e-13·max|R_jj|) or the
//! system has fewer rows than columns, the minimum-norm solution from nalgebra's SVD (same
//! relative cut-off) is used instead, so that unidentifiable unknowns come out as zero rather
//! than as huge cancelling values.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::qr::no_pivoting::{factor, solve};
use faer::{Mat, Par};
use nalgebra::DMatrix;

const RANK_TOL: f64 = 1e-13;

/// X minimising ‖A X − B‖_F (column by column).
pub(crate) fn lstsq(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, n) = a.shape();
    assert_eq!(b.nrows(), m, "lstsq: rhs has {} rows, design {}", b.nrows(), m);
    let nrhs = b.ncols();
    if n == 0 {
        return DMatrix::zeros(0, nrhs);
    }
    let scale: Vec<f64> = (0..n)
        .map(|j| {
            let s = a.column(j).norm();
            if s > 0.0 {
                1.0 / s
            } else {
                1.0
            }
        })
        .collect();
    if m < n {
        return svd_solve(a, b, &scale);
    }
    let mut qr = Mat::<f64>::from_fn(m, n, |i, j| a[(i, j)] * scale[j]);
    let bs = factor::recommended_block_size::<f64>(m, n);
    let mut q_coeff = Mat::<f64>::zeros(bs, n);
    {
        let mut buf = MemBuffer::new(factor::qr_in_place_scratch::<f64>(m, n, bs, Par::Seq, Default::default()));
        factor::qr_in_place(qr.as_mut(), q_coeff.as_mut(), Par::Seq, MemStack::new(&mut buf), Default::default());
    }
    let dmax = (0..n).fold(0.0f64, |acc, i| acc.max(qr[(i, i)].abs()));
    let dmin = (0..n).fold(f64::INFINITY, |acc, i| acc.min(qr[(i, i)].abs()));
    if dmin.is_nan() || dmin <= RANK_TOL * dmax {
        return svd_solve(a, b, &scale);
    }
    // Householder basis (unit lower trapezoidal) and R (upper triangular), as faer's Qr splits.
    let basis = Mat::<f64>::from_fn(m, n, |i, j| match i.cmp(&j) {
        std::cmp::Ordering::Less => 0.0,
        std::cmp::Ordering::Equal => 1.0,
        std::cmp::Ordering::Greater => qr[(i, j)],
    });
    let r = Mat::<f64>::from_fn(n, n, |i, j| if i <= j { qr[(i, j)] } else { 0.0 });
    let mut rhs = Mat::<f64>::from_fn(m, nrhs, |i, j| b[(i, j)]);
    {
        let mut buf = MemBuffer::new(solve::solve_lstsq_in_place_scratch::<f64>(m, n, bs, nrhs, Par::Seq));
        solve::solve_lstsq_in_place(
            basis.as_ref(),
            q_coeff.as_ref(),
            r.as_ref(),
            rhs.as_mut(),
            Par::Seq,
            MemStack::new(&mut buf),
        );
    }
    DMatrix::from_fn(n, nrhs, |i, j| rhs[(i, j)] * scale[i])
}

/// Least squares for the many small systems of the minimum-state inner loop: column-major
/// `a` (m × n, overwritten), one right-hand side `b` (m, overwritten). Same method as [`lstsq`]
/// (column equilibration, Householder QR, SVD fallback when numerically rank deficient), written
/// out on slices: faer's generic QR is instantiated in this crate, and at the dev profile's
/// opt-level 0 it costs ~2 ms for a 170 × 8 system, which made a 500-iteration fit take 40 s.
///
/// `row_end[j]` (optional, non-decreasing) says that rows ≥ `row_end[j]` of columns 0..=j are
/// zero: the reflector of column j then only spans rows j..row_end[j] (stacked upper-triangular
/// blocks ordered row-of-block-major have row_end[j] = (j+1)·n_blocks; it saves ~2/3 of the work).
///
/// The arithmetic is the column-at-a-time Householder QR's, operation for operation (every sum a
/// chain in ascending row order), so the result does not depend on how the loops are grouped.
pub(crate) fn small_lstsq(a: &mut [f64], m: usize, n: usize, b: &mut [f64], row_end: Option<&[usize]>) -> Vec<f64> {
    assert!(a.len() == m * n && b.len() == m, "small_lstsq: inconsistent sizes");
    if let Some(re) = row_end {
        assert!(re.len() == n && re.windows(2).all(|w| w[0] <= w[1]) && re.iter().all(|&r| r <= m));
    }
    if n == 0 {
        return Vec::new();
    }
    if m < n {
        let x = lstsq(&DMatrix::from_column_slice(m, n, a), &DMatrix::from_column_slice(m, 1, b));
        return x.column(0).iter().copied().collect();
    }
    WORK.with(|w| {
        let mut w = w.borrow_mut();
        let w = &mut *w;
        // The originals, for the SVD fallback.
        w.orig_a.clear();
        w.orig_a.extend_from_slice(a);
        w.orig_b.clear();
        w.orig_b.extend_from_slice(b);
        w.scale.clear();
        w.scale.resize(n, 1.0);
        for (j, sc) in w.scale.iter_mut().enumerate() {
            let col = &mut a[j * m..(j + 1) * m];
            let s = col.iter().fold(0.0, |s, &x| s + x * x).sqrt();
            if s > 0.0 {
                *sc = 1.0 / s;
                col.iter_mut().for_each(|x| *x /= s);
            }
        }
        w.diag.clear();
        w.diag.resize(n, 0.0);
        for j in 0..n {
            let me = row_end.map_or(m, |re| re[j].max(j + 1));
            let (head, tail) = a.split_at_mut((j + 1) * m);
            let v = &mut head[j * m + j..j * m + me];
            let alpha = v.iter().fold(0.0, |s, &x| s + x * x).sqrt();
            if alpha == 0.0 {
                continue;
            }
            let beta = if v[0] > 0.0 { -alpha } else { alpha };
            v[0] -= beta;
            w.diag[j] = beta;
            let vn2 = v.iter().fold(0.0, |s, &x| s + x * x);
            if vn2 == 0.0 {
                continue;
            }
            let tau = 2.0 / vn2;
            let v: &[f64] = v;
            // Each later column (and b) gets a ← a − τ (v·a) v. Every dot is one chain over the
            // rows in ascending order, as a column-at-a-time loop runs it; four columns' chains
            // run side by side so that they overlap in the pipeline.
            let rows = j..me;
            let mut cols = tail.chunks_exact_mut(m);
            while let (Some(c0), Some(c1), Some(c2), Some(c3)) = (cols.next(), cols.next(), cols.next(), cols.next()) {
                let (c0, c1, c2, c3) =
                    (&mut c0[rows.clone()], &mut c1[rows.clone()], &mut c2[rows.clone()], &mut c3[rows.clone()]);
                let (mut s0, mut s1, mut s2, mut s3) = (0.0, 0.0, 0.0, 0.0);
                for ((((&vr, x0), x1), x2), x3) in v.iter().zip(&*c0).zip(&*c1).zip(&*c2).zip(&*c3) {
                    s0 += vr * x0;
                    s1 += vr * x1;
                    s2 += vr * x2;
                    s3 += vr * x3;
                }
                for (c, s) in [(c0, s0), (c1, s1), (c2, s2), (c3, s3)] {
                    reflect(c, v, s * tau);
                }
            }
            // The 0–3 columns left (the four-at-a-time loop above consumed whole groups only).
            let done = (n - j - 1) / 4 * 4;
            for c in tail.chunks_exact_mut(m).skip(done) {
                let c = &mut c[rows.clone()];
                let s = v.iter().zip(&*c).fold(0.0, |s, (&vr, &x)| s + vr * x);
                reflect(c, v, s * tau);
            }
            let bb = &mut b[rows];
            let s = v.iter().zip(&*bb).fold(0.0, |s, (&vr, &x)| s + vr * x);
            reflect(bb, v, s * tau);
        }
        let dmax = w.diag.iter().fold(0.0f64, |acc, d| acc.max(d.abs()));
        let dmin = w.diag.iter().fold(f64::INFINITY, |acc, d| acc.min(d.abs()));
        if dmin.is_nan() || dmin <= RANK_TOL * dmax {
            // A zero design (an element with zero weight at every point) has the minimum-norm
            // solution 0; the SVD below would only find that out slowly.
            if w.orig_a.iter().all(|&v| v == 0.0) {
                return vec![0.0; n];
            }
            let x = svd_solve(
                &DMatrix::from_column_slice(m, n, &w.orig_a),
                &DMatrix::from_column_slice(m, 1, &w.orig_b),
                &w.scale,
            );
            return x.column(0).iter().copied().collect();
        }
        // Back substitution in the equilibrated variables, then unscale.
        let mut y = vec![0.0; n];
        for i in (0..n).rev() {
            let mut s = b[i];
            for k in i + 1..n {
                s -= a[k * m + i] * y[k];
            }
            y[i] = s / w.diag[i];
        }
        y.iter_mut().zip(&w.scale).for_each(|(y, s)| *y *= s);
        y
    })
}

/// c ← c − s v (one Householder update of a column).
#[inline]
fn reflect(c: &mut [f64], v: &[f64], s: f64) {
    for (x, &vr) in c.iter_mut().zip(v) {
        *x -= s * vr;
    }
}

/// The buffers [`small_lstsq`] reuses between calls on a thread (it runs thousands of times
/// per fit).
#[derive(Default)]
struct Work {
    orig_a: Vec<f64>,
    orig_b: Vec<f64>,
    scale: Vec<f64>,
    diag: Vec<f64>,
}

thread_local! {
    static WORK: std::cell::RefCell<Work> = std::cell::RefCell::new(Work::default());
}

fn svd_solve(a: &DMatrix<f64>, b: &DMatrix<f64>, scale: &[f64]) -> DMatrix<f64> {
    let n = a.ncols();
    let mut s = a.clone();
    for (j, &sc) in scale.iter().enumerate() {
        s.column_mut(j).scale_mut(sc);
    }
    let svd = s.svd(true, true);
    let smax = svd.singular_values.iter().fold(0.0f64, |a, &v| a.max(v));
    let mut x = svd.solve(b, RANK_TOL * smax).unwrap_or_else(|_| DMatrix::zeros(n, b.ncols()));
    for (i, &sc) in scale.iter().enumerate() {
        x.row_mut(i).scale_mut(sc);
    }
    x
}

/// 2-norm condition number of the column-equilibrated design (∞ if rank deficient).
pub(crate) fn condition(a: &DMatrix<f64>) -> f64 {
    let n = a.ncols();
    if n == 0 {
        return 1.0;
    }
    let mut s = a.clone();
    for j in 0..n {
        let c = s.column(j).norm();
        if c > 0.0 {
            s.column_mut(j).scale_mut(1.0 / c);
        }
    }
    let sv = s.singular_values();
    let smax = sv.iter().fold(0.0f64, |a, &v| a.max(v));
    let smin = if a.nrows() < n { 0.0 } else { sv.iter().fold(f64::INFINITY, |a, &v| a.min(v)) };
    if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lstsq_matches_normal_equations() {
        let a = DMatrix::from_row_slice(5, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0, 1.0, 4.0]);
        let b = DMatrix::from_row_slice(5, 1, &[1.0, 2.9, 5.1, 7.0, 9.0]);
        let x = lstsq(&a, &b);
        let xn = (a.transpose() * &a).try_inverse().unwrap() * a.transpose() * &b;
        assert!((&x - &xn).norm() < 1e-13, "{x} vs {xn}");
    }

    #[test]
    fn small_lstsq_matches_faer_lstsq() {
        let (m, n) = (40, 6);
        let a = DMatrix::from_fn(m, n, |i, j| ((i * 7 + j * 13) % 17) as f64 + (i as f64 * 0.3).sin() * (j + 1) as f64);
        let b = DMatrix::from_fn(m, 1, |i, _| (i as f64).cos());
        let x = lstsq(&a, &b);
        let y = small_lstsq(&mut a.as_slice().to_vec(), m, n, &mut b.as_slice().to_vec(), None);
        for i in 0..n {
            assert!((x[(i, 0)] - y[i]).abs() < 1e-12 * x.norm(), "{i}: {} vs {}", x[(i, 0)], y[i]);
        }
        // Rank deficient: falls back to the minimum-norm solution.
        let mut a2 = a.clone();
        a2.column_mut(3).fill(0.0);
        let y = small_lstsq(&mut a2.as_slice().to_vec(), m, n, &mut b.as_slice().to_vec(), None);
        let x = lstsq(&a2, &b);
        assert!(y[3].abs() < 1e-14, "{}", y[3]);
        for i in 0..n {
            assert!((x[(i, 0)] - y[i]).abs() < 1e-12 * x.norm());
        }
    }

    #[test]
    fn small_lstsq_of_a_zero_design_is_zero_as_the_svd_gives_it() {
        let (m, n) = (12, 5);
        let b: Vec<f64> = (0..m).map(|i| (i as f64).sin()).collect();
        let y = small_lstsq(&mut vec![0.0; m * n], m, n, &mut b.clone(), None);
        let x = lstsq(&DMatrix::zeros(m, n), &DMatrix::from_column_slice(m, 1, &b));
        assert_eq!(y, vec![0.0; n]);
        assert!(x.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn small_lstsq_groups_of_four_columns_equal_one_at_a_time() {
        // 1..=9 unknowns: every remainder of the four-column groups; the column-at-a-time
        // Householder QR written out here is the reference, bit for bit.
        for n in 1..=9 {
            let m = 3 * n + 2;
            let a = DMatrix::from_fn(m, n, |i, j| {
                ((i * 5 + j * 11) % 13) as f64 - 6.0 + (i as f64 * 0.37 + j as f64).cos()
            });
            let b: Vec<f64> = (0..m).map(|i| (i as f64 * 0.9).sin()).collect();
            let y = small_lstsq(&mut a.as_slice().to_vec(), m, n, &mut b.clone(), None);
            let (mut a, mut b) = (a.as_slice().to_vec(), b);
            let mut scale = vec![1.0; n];
            for j in 0..n {
                let s = (0..m).fold(0.0, |s, r| s + a[j * m + r] * a[j * m + r]).sqrt();
                scale[j] = 1.0 / s;
                (0..m).for_each(|r| a[j * m + r] /= s);
            }
            let mut diag = vec![0.0; n];
            for j in 0..n {
                let alpha = (j..m).fold(0.0, |s, r| s + a[j * m + r] * a[j * m + r]).sqrt();
                let beta = if a[j * m + j] > 0.0 { -alpha } else { alpha };
                a[j * m + j] -= beta;
                diag[j] = beta;
                let tau = 2.0 / (j..m).fold(0.0, |s, r| s + a[j * m + r] * a[j * m + r]);
                for k in j + 1..n {
                    let s = (j..m).fold(0.0, |s, r| s + a[j * m + r] * a[k * m + r]) * tau;
                    (j..m).for_each(|r| a[k * m + r] -= s * a[j * m + r]);
                }
                let s = (j..m).fold(0.0, |s, r| s + a[j * m + r] * b[r]) * tau;
                (j..m).for_each(|r| b[r] -= s * a[j * m + r]);
            }
            let mut x = vec![0.0; n];
            for i in (0..n).rev() {
                let s = (i + 1..n).fold(b[i], |s, k| s - a[k * m + i] * x[k]);
                x[i] = s / diag[i];
            }
            x.iter_mut().zip(&scale).for_each(|(x, s)| *x *= s);
            assert_eq!(
                y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "n = {n}"
            );
        }
    }

    #[test]
    fn small_lstsq_banded_equals_dense() {
        // Three stacked 4×4 upper-triangular blocks, rows ordered row-of-block-major.
        let (na, nb) = (4, 3);
        let m = na * nb;
        let mut a = DMatrix::zeros(m, na);
        for s in 0..nb {
            for q in 0..na {
                for r in 0..=q {
                    a[(r * nb + s, q)] = 1.0 + ((s * 31 + q * 7 + r * 3) % 11) as f64;
                }
            }
        }
        let b = DMatrix::from_fn(m, 1, |i, _| (i as f64 * 0.7).sin());
        let re: Vec<usize> = (0..na).map(|q| (q + 1) * nb).collect();
        let x = small_lstsq(&mut a.as_slice().to_vec(), m, na, &mut b.as_slice().to_vec(), None);
        let y = small_lstsq(&mut a.as_slice().to_vec(), m, na, &mut b.as_slice().to_vec(), Some(&re));
        let z = lstsq(&a, &b);
        for i in 0..na {
            assert!((x[i] - y[i]).abs() < 1e-13 && (x[i] - z[(i, 0)]).abs() < 1e-12);
        }
    }

    #[test]
    fn lstsq_rank_deficient_gives_min_norm() {
        // Second column zero, third equals the first: min-norm splits evenly, zero column gets 0.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 1.0, 2.0, 0.0, 2.0, 3.0, 0.0, 3.0]);
        let b = DMatrix::from_row_slice(3, 1, &[2.0, 4.0, 6.0]);
        let x = lstsq(&a, &b);
        assert!((x[(0, 0)] - 1.0).abs() < 1e-12 && x[(1, 0)].abs() < 1e-12);
        assert!((x[(2, 0)] - 1.0).abs() < 1e-12);
        assert!(condition(&a).is_infinite() || condition(&a) > 1e13);
    }
}
