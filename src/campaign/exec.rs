//! The campaign's runs on every core: `jobs` scoped threads take the next run from a shared
//! index until none is left (or the stop limit is reached, or a run failed), so the cores stay
//! busy whatever the runs' lengths. What a run is, is the caller's closure (it builds its own
//! plant, so no state is shared between runs); results are written by the closure, so the
//! order in which runs finish does not matter.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use super::progress::Progress;
use super::CampaignError;

/// Runs `run(i)` for i in 0..n on `jobs` threads, at most `limit` of them (None: all); returns
/// how many were run. The first failure (lowest index) is the error; the runs already started
/// finish, no new one starts.
pub fn run_parallel<F>(
    n: usize,
    jobs: usize,
    limit: Option<usize>,
    progress: &Mutex<Progress>,
    run: F,
) -> Result<usize, CampaignError>
where
    F: Fn(usize) -> Result<(), CampaignError> + Sync,
{
    let n = limit.map_or(n, |l| l.min(n));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let failure: Mutex<Option<(usize, CampaignError)>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            s.spawn(|| {
                while !stop.load(Ordering::Relaxed) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    match run(i) {
                        Ok(()) => {
                            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                            progress.lock().unwrap_or_else(|p| p.into_inner()).update(d);
                        }
                        Err(e) => {
                            stop.store(true, Ordering::Relaxed);
                            let mut f = failure.lock().unwrap_or_else(|p| p.into_inner());
                            if f.as_ref().is_none_or(|(j, _)| i < *j) {
                                *f = Some((i, e));
                            }
                        }
                    }
                }
            });
        }
    });
    match failure.into_inner().unwrap_or_else(|p| p.into_inner()) {
        Some((_, e)) => Err(e),
        None => Ok(done.into_inner()),
    }
}
