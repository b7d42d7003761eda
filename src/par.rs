//! Independent items on every core: an ordered parallel map on scoped threads (std only).
//!
//! Owns the one pattern the analyses share: n independent computations (flutter sweep points,
//! the gate's candidate lag counts) taken from a shared index by `threads` workers, results
//! handed back in item order. Each item is the same computation it is alone, so the results are
//! the same bits on any thread count and in any finishing order.

use std::sync::atomic::{AtomicUsize, Ordering};

/// `f(i)` for i in 0..n on `threads` threads (None: every core), in item order; `progress` is
/// called once per finished item, on the calling thread.
pub fn map_ordered<T: Send>(
    n: usize,
    threads: Option<usize>,
    f: &(dyn Fn(usize) -> T + Sync),
    progress: &mut dyn FnMut(),
) -> Vec<T> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let workers = threads.unwrap_or(cores).min(n).max(1);
    if workers == 1 {
        return (0..n)
            .map(|i| {
                let r = f(i);
                progress();
                r
            })
            .collect();
    }
    let next = AtomicUsize::new(0);
    let mut out: Vec<Option<T>> = (0..n).map(|_| None).collect();
    std::thread::scope(|sc| {
        let (tx, rx) = std::sync::mpsc::channel();
        for _ in 0..workers {
            let tx = tx.clone();
            let next = &next;
            sc.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n || tx.send((i, f(i))).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for (i, r) in rx {
            out[i] = Some(r);
            progress();
        }
    });
    out.into_iter().map(|r| r.expect("every item computed")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_item_order_on_any_thread_count() {
        let f = |i: usize| (0..=i).map(|k| (k as f64).sqrt()).sum::<f64>();
        let one = map_ordered(37, Some(1), &f, &mut || {});
        for t in [2, 3, 8] {
            let mut calls = 0;
            let many = map_ordered(37, Some(t), &f, &mut || calls += 1);
            assert_eq!(calls, 37);
            assert_eq!(
                one.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                many.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
        assert!(map_ordered(0, None, &f, &mut || {}).is_empty());
    }
}
