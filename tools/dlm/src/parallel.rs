//! Parallel evaluation over the columns of a column-major matrix with `std::thread::scope`
//! (no thread pool, no allocation per element): the columns are split into one contiguous
//! block per thread, each thread fills its block in place.

/// The number of threads to use: `requested` if non-zero, else the available cores.
pub fn threads(requested: usize) -> usize {
    if requested > 0 {
        requested
    } else {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    }
}

/// Fill the column-major `data` (`n_rows` rows) column by column: `f(col_index, column)`,
/// on `threads` threads.
pub fn fill_columns<T, F>(data: &mut [T], n_rows: usize, threads: usize, f: F)
where
    T: Send,
    F: Fn(usize, &mut [T]) + Sync,
{
    if n_rows == 0 || data.is_empty() {
        return;
    }
    let n_cols = data.len() / n_rows;
    let threads = threads.clamp(1, n_cols);
    let per = n_cols.div_ceil(threads);
    if threads == 1 {
        for (c, col) in data.chunks_mut(n_rows).enumerate() {
            f(c, col);
        }
        return;
    }
    std::thread::scope(|scope| {
        for (t, block) in data.chunks_mut(per * n_rows).enumerate() {
            let f = &f;
            scope.spawn(move || {
                for (i, col) in block.chunks_mut(n_rows).enumerate() {
                    f(t * per + i, col);
                }
            });
        }
    });
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_column_once() {
        let (nr, nc) = (3, 7);
        for th in 1..5 {
            let mut d = vec![0usize; nr * nc];
            super::fill_columns(&mut d, nr, th, |c, col| {
                for (r, x) in col.iter_mut().enumerate() {
                    *x += c * 10 + r + 1;
                }
            });
            for c in 0..nc {
                for r in 0..nr {
                    assert_eq!(d[c * nr + r], c * 10 + r + 1);
                }
            }
        }
    }
}
