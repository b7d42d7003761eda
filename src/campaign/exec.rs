//! The campaign's runs on every core: `jobs` scoped threads take the next run from a shared
//! queue until none is left (or the stop limit is reached, or a run failed), so the cores stay
//! busy whatever the runs' lengths. What a run is, is the caller's: a closure per run
//! ([`run_parallel`]: it builds its own plant, so no state is shared between runs), or a worker
//! per thread that takes runs from the [`Queue`] itself and may keep several going at once
//! ([`run_workers`]: the lockstep blocks of one batched plant). Results are written by the
//! caller, so the order in which runs finish does not matter.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use super::progress::Progress;
use super::CampaignError;

/// The runs 0..len() shared by the workers, with the first failure and the progress.
pub struct Queue<'p> {
    n: usize,
    jobs: usize,
    next: AtomicUsize,
    done: AtomicUsize,
    stop: AtomicBool,
    failure: Mutex<Option<(usize, CampaignError)>>,
    progress: &'p Mutex<Progress>,
}

impl Queue<'_> {
    /// The next run to start; None when every run was taken or a run failed.
    pub fn take(&self) -> Option<usize> {
        if self.stop.load(Ordering::Relaxed) {
            return None;
        }
        let i = self.next.fetch_add(1, Ordering::Relaxed);
        (i < self.n).then_some(i)
    }

    /// Run `i` ended with `result`. The first failure (lowest index) is the campaign's error;
    /// once one failed no run starts (the ones going finish).
    pub fn finish(&self, i: usize, result: Result<(), CampaignError>) {
        match result {
            Ok(()) => {
                let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
                self.progress.lock().unwrap_or_else(|p| p.into_inner()).update(d);
            }
            Err(e) => {
                self.stop.store(true, Ordering::Relaxed);
                let mut f = self.failure.lock().unwrap_or_else(|p| p.into_inner());
                if f.as_ref().is_none_or(|(j, _)| i < *j) {
                    *f = Some((i, e));
                }
            }
        }
    }

    /// Runs in the queue (after the stop limit).
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The worker threads.
    pub fn jobs(&self) -> usize {
        self.jobs
    }
}

/// Runs `worker(&queue)` on `jobs` threads over the runs 0..n, at most `limit` of them (None:
/// all); each worker takes runs with [`Queue::take`] and reports each with [`Queue::finish`].
/// Returns how many finished, or the first failure (lowest index).
pub fn run_workers<W>(
    n: usize,
    jobs: usize,
    limit: Option<usize>,
    progress: &Mutex<Progress>,
    worker: W,
) -> Result<usize, CampaignError>
where
    W: Fn(&Queue<'_>) + Sync,
{
    let n = limit.map_or(n, |l| l.min(n));
    let jobs = jobs.clamp(1, n.max(1));
    let queue = Queue {
        n,
        jobs,
        next: AtomicUsize::new(0),
        done: AtomicUsize::new(0),
        stop: AtomicBool::new(false),
        failure: Mutex::new(None),
        progress,
    };
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| worker(&queue));
        }
    });
    match queue.failure.into_inner().unwrap_or_else(|p| p.into_inner()) {
        Some((_, e)) => Err(e),
        None => Ok(queue.done.into_inner()),
    }
}

/// Runs `run(i)` for i in 0..n on `jobs` threads, one run at a time per thread, at most `limit`
/// of them (None: all); returns how many were run. The first failure (lowest index) is the
/// error; the runs already started finish, no new one starts.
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
    run_workers(n, jobs, limit, progress, |q| {
        while let Some(i) = q.take() {
            q.finish(i, run(i));
        }
    })
}
