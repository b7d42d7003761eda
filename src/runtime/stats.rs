//! Timing statistics with fixed memory: a log-linear histogram (HDR-style, 16 linear
//! sub-buckets per power of two, ≤ 6.25 % relative bucket width) and per-run counters.

/// Sub-bucket bits per octave.
const SUB_BITS: u32 = 4;
const SUB: usize = 1 << SUB_BITS;
/// Buckets: values < 16 exact, then 16 per octave up to 2⁶⁴.
const N_BUCKETS: usize = SUB + (64 - SUB_BITS as usize) * SUB;

/// Histogram of u64 samples (ns), fixed 7.7 KiB, no allocation after construction.
#[derive(Clone)]
pub struct Histogram {
    counts: Box<[u64; N_BUCKETS]>,
    count: u64,
    sum: u128,
    min: u64,
    max: u64,
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Histogram").field("count", &self.count).field("min", &self.min).field("max", &self.max).finish()
    }
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

#[inline]
fn bucket_of(v: u64) -> usize {
    if v < SUB as u64 {
        return v as usize;
    }
    let e = 63 - v.leading_zeros(); // ≥ SUB_BITS
    let sub = ((v >> (e - SUB_BITS)) as usize) & (SUB - 1);
    SUB + (e - SUB_BITS) as usize * SUB + sub
}

/// Largest value that falls in bucket `b`.
fn bucket_upper(b: usize) -> u64 {
    if b < SUB {
        return b as u64;
    }
    let e = (b - SUB) / SUB + SUB_BITS as usize;
    let sub = ((b - SUB) % SUB) as u64;
    let lo = (1u64 << e) + (sub << (e - SUB_BITS as usize));
    lo.saturating_add((1u64 << (e - SUB_BITS as usize)) - 1)
}

impl Histogram {
    pub fn new() -> Self {
        Self { counts: Box::new([0; N_BUCKETS]), count: 0, sum: 0, min: u64::MAX, max: 0 }
    }

    #[inline]
    pub fn record(&mut self, v: u64) {
        self.counts[bucket_of(v)] += 1;
        self.count += 1;
        self.sum += v as u128;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.count = 0;
        self.sum = 0;
        self.min = u64::MAX;
        self.max = 0;
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn max(&self) -> u64 {
        self.max
    }

    pub fn min(&self) -> Option<u64> {
        (self.count > 0).then_some(self.min)
    }

    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum as f64 / self.count as f64
        }
    }

    /// Value at quantile `q` ∈ [0, 1]: the upper edge of the bucket holding the ⌈q·n⌉-th sample,
    /// capped at the exact maximum (so the reported value over-estimates by < 6.25 %). 0 if empty.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut acc = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            acc += c;
            if acc >= rank {
                return bucket_upper(b).min(self.max);
            }
        }
        self.max
    }
}

/// Percentile summary of one histogram, ns.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Percentiles {
    pub count: u64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub max: u64,
    pub mean: f64,
}

impl Percentiles {
    pub fn of(h: &Histogram) -> Self {
        Self {
            count: h.count(),
            p50: h.quantile(0.5),
            p90: h.quantile(0.9),
            p99: h.quantile(0.99),
            p999: h.quantile(0.999),
            max: h.max(),
            mean: h.mean(),
        }
    }
}

/// Per-run timing of the real-time loop.
#[derive(Debug, Clone, Default)]
pub struct TimingStats {
    /// wake − deadline, ns (free-running only).
    pub lateness: Histogram,
    /// Work per tick (controls, command, step, record, publish), ns.
    pub compute: Histogram,
    pub ticks: u64,
    /// Ticks that woke ≥ one whole period late (a lost cycle).
    pub deadline_misses: u64,
    /// Ticks whose work finished after the next deadline (lateness + compute > period).
    pub overruns: u64,
    /// Grid ticks dropped by the overrun policy.
    pub skipped: u64,
    /// Deadline misses that happened while the thread was running (the host took the CPU; see
    /// [`crate::runtime::pacer`]): a subset of `deadline_misses` no wait strategy can avoid.
    pub host_stall_misses: u64,
}

/// Copyable snapshot of [`TimingStats`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimingSummary {
    pub ticks: u64,
    pub deadline_misses: u64,
    pub overruns: u64,
    pub skipped: u64,
    pub host_stall_misses: u64,
    pub lateness_ns: Percentiles,
    pub compute_ns: Percentiles,
}

impl TimingStats {
    /// The counts of [`summary`](Self::summary) without the percentiles (which scan the
    /// histograms): cheap enough for every tick.
    pub fn summary_counts(&self) -> TimingSummary {
        TimingSummary {
            ticks: self.ticks,
            deadline_misses: self.deadline_misses,
            overruns: self.overruns,
            skipped: self.skipped,
            host_stall_misses: self.host_stall_misses,
            lateness_ns: Percentiles::default(),
            compute_ns: Percentiles::default(),
        }
    }

    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            lateness_ns: Percentiles::of(&self.lateness),
            compute_ns: Percentiles::of(&self.compute),
            ..self.summary_counts()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_monotone_and_cover_u64() {
        let mut prev = 0;
        for v in [0u64, 1, 15, 16, 17, 31, 32, 1000, 1 << 40, u64::MAX - 1, u64::MAX] {
            let b = bucket_of(v);
            assert!(b >= prev && b < N_BUCKETS);
            assert!(bucket_upper(b) >= v, "{v}");
            prev = b;
        }
        assert_eq!(bucket_upper(bucket_of(u64::MAX)), u64::MAX);
    }
}
