//! Plant / runtime benchmark. Prints tables: step cost (baseline and dispatched kernel) against
//! the memory bound of its matrices, batched stepping (K runs) against the single step, pacing lateness at
//! 1 kHz and 10 kHz, and the highest free-running rate with zero deadline misses.
//!
//! `cargo run --release --bin bench_plant -- [--ticks N] [--fifo] [--quick] [--wait W] [--lateness-only]`
//!
//! * `--ticks N`: ticks per lateness run (default: 2 s worth per rate; use 1000000 for p99.9).
//! * `--wait W`: the pacer's wait strategy for the lateness runs: `sleep`, `sleep-spin`,
//!   `slices`, `slices-spin` or `all` (default: every strategy, each with its CPU cost: the
//!   thread's user + system time over the wall time of the run, % of one core).
//! * `--margin-us M`: the spin margin of `sleep-spin` (default 200; a margin of a whole period
//!   spins all the time: every miss left is then the host's, a floor no strategy can beat) and
//!   of `slices-spin` (default 100, at most a quarter of the period).
//! * `--slice-us S`: the slice of `slices` and `slices-spin` (default 100).
//! * `--rates R,..`: the rates of the lateness table, Hz (default 1000,10000).
//! * `--lateness-only`: only the lateness table.
//! * `--step-only`: only the step cost tables (no paced runs).
//! * `--fifo`: SCHED_FIFO 80 + mlockall for the paced runs (needs CAP_SYS_NICE; falls back
//!   with one warning).
//! * `--quick`: shorter runs (smoke test).

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use aeroplant::config::{builtin_with, Overrides};
use aeroplant::plant::batch::BatchPlant;
use aeroplant::plant::discrete::gemv_colmajor;
use aeroplant::plant::kernels::{GemvKernel, KernelKind};
use aeroplant::plant::synthetic::synthetic_aircraft;
use aeroplant::plant::{DiscretePlant, StepOutcome};
use aeroplant::runtime::io::{NoCommands, NoControl, NullSink};
use aeroplant::runtime::{
    apply_realtime, Io, Mode, MonotonicClock, RealtimeSettings, RunEnd, Runtime, RuntimeSettings, TimingSummary,
    WaitStrategy,
};

struct Args {
    ticks: Option<u64>,
    fifo: bool,
    quick: bool,
    waits: Vec<WaitStrategy>,
    /// `--margin-us`, else each strategy's default.
    margin_ns: Option<u64>,
    slice_ns: u64,
    rates: Vec<f64>,
    lateness_only: bool,
    step_only: bool,
}

fn strategies(name: &str) -> Option<Vec<WaitStrategy>> {
    let spin = WaitStrategy::SleepSpin { margin_ns: WaitStrategy::DEFAULT_MARGIN_NS };
    let slices = WaitStrategy::Slices { slice_ns: WaitStrategy::DEFAULT_SLICE_NS };
    let slices_spin = WaitStrategy::default();
    Some(match name {
        "all" => vec![WaitStrategy::Sleep, spin, slices, slices_spin],
        "sleep" => vec![WaitStrategy::Sleep],
        "sleep-spin" => vec![spin],
        "slices" => vec![slices],
        "slices-spin" => vec![slices_spin],
        _ => return None,
    })
}

fn args() -> Args {
    let mut a = Args {
        ticks: None,
        fifo: false,
        quick: false,
        waits: strategies("all").unwrap(),
        margin_ns: None,
        slice_ns: WaitStrategy::DEFAULT_SLICE_NS,
        rates: vec![1000.0, 10_000.0],
        lateness_only: false,
        step_only: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        match s.as_str() {
            "--ticks" => a.ticks = it.next().and_then(|v| v.parse().ok()),
            "--fifo" => a.fifo = true,
            "--quick" => a.quick = true,
            "--lateness-only" => a.lateness_only = true,
            "--step-only" => a.step_only = true,
            "--margin-us" => a.margin_ns = it.next().and_then(|v| v.parse::<u64>().ok()).map(|m| m * 1000),
            "--slice-us" => a.slice_ns = it.next().and_then(|v| v.parse::<u64>().ok()).unwrap_or(100) * 1000,
            "--rates" => {
                a.rates = it.next().unwrap_or_default().split(',').filter_map(|r| r.parse().ok()).collect();
            }
            "--wait" => {
                let w = it.next().unwrap_or_default();
                a.waits = strategies(&w).unwrap_or_else(|| {
                    eprintln!("--wait: expected sleep | sleep-spin | slices | slices-spin | all, got \"{w}\"");
                    std::process::exit(2);
                });
            }
            "-h" | "--help" => {
                println!(
                    "bench_plant [--ticks N] [--fifo] [--quick] [--wait sleep|sleep-spin|slices|slices-spin|all] [--lateness-only] [--step-only]"
                );
                std::process::exit(0);
            }
            other => {
                eprintln!("unknown argument {other}");
                std::process::exit(2);
            }
        }
    }
    a
}

fn profile() -> String {
    let p = if cfg!(debug_assertions) { "debug" } else { "release" };
    let simd = if cfg!(target_feature = "avx512f") {
        "avx512"
    } else if cfg!(target_feature = "avx2") {
        "avx2"
    } else {
        "sse2 (default x86-64)"
    };
    format!("{p}, target features: {simd}")
}

/// A plant with about `n` states (3 surfaces, third-order actuators).
fn plant_of_size(n: usize) -> DiscretePlant {
    let model_states = n.saturating_sub(9).max(8);
    let rest = model_states - 8;
    let n_modes = rest / 3;
    let n_lags = rest - 2 * n_modes;
    let syn = synthetic_aircraft(n_modes, n_lags, &["elevator", "aileron", "rudder"], 2024);
    // The plant `aeroplant simulate` builds without a file (the built-in spec: every default).
    builtin_with(&Overrides::default()).unwrap().build_plant(&syn.model).unwrap()
}

/// Minimum ns per call of `f` over `rounds` bursts of `burst` calls.
fn min_ns(rounds: usize, burst: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::MAX;
    for _ in 0..rounds {
        let t = Instant::now();
        for _ in 0..burst {
            f();
        }
        best = best.min(t.elapsed().as_nanos() as f64 / burst as f64);
    }
    best
}

/// The baseline loop (four columns per pass) compiled with AVX2 + FMA enabled, so LLVM
/// vectorises it with 256-bit registers (the alternative to the intrinsics kernels; measured
/// against them in the step table).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gemv_autovec_avx2(out: &mut [f64], a: &[f64], z: &[f64]) {
    gemv_colmajor(out, a, z)
}

/// Sum of `buf` with 64 independent accumulators (8 registers of 8, enough to hide the add
/// latency behind two loads a cycle): a streaming read the
/// compiler turns into the widest loads `target_feature` allows.
#[inline(always)]
fn sum_stream(buf: &[f64]) -> f64 {
    let mut acc = [0.0f64; 64];
    let mut it = buf.chunks_exact(64);
    for c in &mut it {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += v;
        }
    }
    acc.iter().sum::<f64>() + it.remainder().iter().sum::<f64>()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_stream_avx2(buf: &[f64]) -> f64 {
    sum_stream(buf)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn sum_stream_avx512(buf: &[f64]) -> f64 {
    sum_stream(buf)
}

/// Read bandwidth (bytes/ns) of a streaming sum over a warm buffer of `bytes` (the cache level
/// a buffer of that size lives in: L2 for the plant's matrices), best over the widest loads the
/// CPU has.
fn read_bandwidth(bytes: usize, rounds: usize) -> f64 {
    let buf: Vec<f64> = (0..bytes / 8).map(|i| (i % 7) as f64).collect();
    let reps = (4_000_000 / bytes.max(1)).max(4);
    let mut best = f64::MAX;
    for _ in 0..rounds {
        best = best.min(min_ns(1, reps, || {
            #[cfg(target_arch = "x86_64")]
            let s = if is_x86_feature_detected!("avx512f") {
                // SAFETY: avx512f detected on this CPU.
                unsafe { sum_stream_avx512(black_box(&buf)) }
            } else if is_x86_feature_detected!("avx2") {
                // SAFETY: avx2 detected on this CPU.
                unsafe { sum_stream_avx2(black_box(&buf)) }
            } else {
                sum_stream(black_box(&buf))
            };
            #[cfg(not(target_arch = "x86_64"))]
            let s = sum_stream(black_box(&buf));
            black_box(s);
        }));
    }
    (buf.len() * 8) as f64 / best
}

fn step_cost_table(quick: bool) {
    println!("\n## Step cost (min over interleaved bursts, ns/step)\n");
    let best = KernelKind::best();
    println!("dispatched kernel on this CPU: {} (AEROPLANT_KERNEL unset)", best.name());
    println!(
        "memory bound = bytes of [Φ Γ] and the dense rows of [C D] read per step / read bandwidth of a streaming sum over a warm buffer of the same size, measured in this run\n"
    );
    println!(
        "| n states | n outputs | matrix KiB/step | read GB/s | bound ns | step baseline | step dispatched | step/bound (baseline) | step/bound (dispatched) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let rounds = if quick { 30 } else { 200 };
    let mut mv_rows = Vec::new();
    for n in [20, 60, 140, 300] {
        let mut pd = plant_of_size(n);
        let mut pb = pd.clone();
        pb.set_kernel(KernelKind::Baseline).unwrap();
        pd.set_kernel(best).unwrap();
        let ns = pd.n_states();
        let ny = pd.n_outputs();
        let bytes = pd.matrix_bytes_per_step();
        let mut y = vec![0.0; ny];
        let g: Vec<f64> = pd.state_update_matrix().to_vec();
        let nz = g.len() / ns;
        let x: Vec<f64> = (0..nz).map(|i| 1e-3 * (i as f64).sin()).collect();
        let mut out = vec![0.0; ns];
        let burst = (200_000 / (ns * ns)).max(50);
        let kernels: Vec<GemvKernel> = KernelKind::ALL.into_iter().filter_map(GemvKernel::new).collect();
        let (mut t_b, mut t_d) = (f64::MAX, f64::MAX);
        let mut t_k = vec![f64::MAX; kernels.len()];
        let mut t_auto = f64::MAX;
        let mut k = 0u64;
        // Interleave (others load the machine).
        for _ in 0..rounds {
            for (p, t) in [(&mut pb, &mut t_b), (&mut pd, &mut t_d)] {
                *t = t.min(min_ns(1, burst, || {
                    k += 1;
                    let u = [0.01 * ((k >> 9) & 1) as f64, 0.0, -0.005];
                    black_box(p.step(black_box(&u), &mut y));
                }));
            }
            for (kern, t) in kernels.iter().zip(t_k.iter_mut()) {
                *t = t.min(min_ns(1, burst, || {
                    kern.gemv(&mut out, black_box(&g), black_box(&x));
                    black_box(&out);
                }));
            }
            #[cfg(target_arch = "x86_64")]
            if KernelKind::Avx2Fma.available() {
                t_auto = t_auto.min(min_ns(1, burst, || {
                    // SAFETY: avx2 + fma detected on this CPU.
                    unsafe { gemv_autovec_avx2(&mut out, black_box(&g), black_box(&x)) };
                    black_box(&out);
                }));
            }
        }
        let bw = read_bandwidth(bytes, rounds / 4 + 5);
        let bound = bytes as f64 / bw;
        println!(
            "| {ns} | {ny} | {:.1} | {bw:.1} | {bound:.0} | {t_b:.0} | {t_d:.0} | {:.2} | {:.2} |",
            bytes as f64 / 1024.0,
            t_b / bound,
            t_d / bound
        );
        let gbound = (g.len() * 8) as f64 / bw;
        mv_rows.push((ns, nz, gbound, kernels.iter().map(|k| k.kind().name()).zip(t_k).collect::<Vec<_>>(), t_auto));
    }
    println!("\nplant.step = [Φ Γ]·[x; u] + actuator clamps + divergence check + y = [C D]·[x⁺; u].");
    println!("\n### [Φ Γ]·[x; u] alone, per kernel (ns; bound = its bytes / the read bandwidth above)\n");
    println!("| n | columns | bound | kernel: ns (ratio to bound) | baseline loop autovectorised under avx2,fma |");
    println!("|---|---|---|---|---|");
    for (ns, nz, gbound, ts, t_auto) in mv_rows {
        let cells: Vec<String> = ts.iter().map(|(name, t)| format!("{name}: {t:.0} ({:.2})", t / gbound)).collect();
        let auto = if t_auto < f64::MAX { format!("{t_auto:.0} ({:.2})", t_auto / gbound) } else { "-".into() };
        println!("| {ns} | {nz} | {gbound:.0} | {} | {auto} |", cells.join(", "));
    }
}

/// Independent FMA chains of the peak-rate micro-benchmark: more than the FMA latency (4
/// cycles on Zen 5) times the FMA pipes (2), fewer than the registers.
const FMA_CHAINS: usize = 16;

/// `iters` rounds of [`FMA_CHAINS`] independent 8-wide fused multiply-adds (no loads, no
/// dependency between the chains).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fma512_chains(iters: usize) -> f64 {
    use std::arch::x86_64::*;
    let mut acc = [_mm512_set1_pd(1.0); FMA_CHAINS];
    let (m, a) = (_mm512_set1_pd(black_box(0.999_999)), _mm512_set1_pd(black_box(1e-9)));
    for _ in 0..iters {
        for r in acc.iter_mut() {
            *r = _mm512_fmadd_pd(*r, m, a);
        }
    }
    let mut s = _mm512_setzero_pd();
    for r in acc {
        s = _mm512_add_pd(s, r);
    }
    _mm512_reduce_add_pd(s)
}

/// As [`fma512_chains`], 4-wide (AVX2 + FMA).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma256_chains(iters: usize) -> f64 {
    use std::arch::x86_64::*;
    let mut acc = [_mm256_set1_pd(1.0); FMA_CHAINS];
    let (m, a) = (_mm256_set1_pd(black_box(0.999_999)), _mm256_set1_pd(black_box(1e-9)));
    for _ in 0..iters {
        for r in acc.iter_mut() {
            *r = _mm256_fmadd_pd(*r, m, a);
        }
    }
    let mut out = [0.0f64; 4];
    let mut s = _mm256_setzero_pd();
    for r in acc {
        s = _mm256_add_pd(s, r);
    }
    // SAFETY: 4 doubles into a local array of 4.
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), s) };
    out.iter().sum()
}

/// Peak FMA instructions per ns of `kind`'s vector width (AVX-512: 8 doubles, AVX2: 4), the
/// minimum time over `rounds` bursts of independent chains; None for the baseline (no FMA).
fn fma_peak_per_ns(kind: KernelKind, rounds: usize) -> Option<f64> {
    const ITERS: usize = 20_000;
    let mut best = f64::MAX;
    for _ in 0..rounds {
        let t = Instant::now();
        let v = match kind {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the kernel kinds are only chosen when available (avx512f detected).
            KernelKind::Avx512 if kind.available() => unsafe { fma512_chains(black_box(ITERS)) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: avx2 + fma detected.
            KernelKind::Avx2Fma if kind.available() => unsafe { fma256_chains(black_box(ITERS)) },
            _ => return None,
        };
        black_box(v);
        best = best.min(t.elapsed().as_nanos() as f64);
    }
    Some((FMA_CHAINS * ITERS) as f64 / best)
}

/// Per-run cost of a [`BatchPlant`] step (n = 140) against the single step of the same plant
/// with the same kernel and with the baseline kernel, and against the compute roof.
fn batch_table(quick: bool) {
    println!("\n## Batched stepping, n = 140 (min over interleaved bursts, ns)\n");
    let rounds = if quick { 20 } else { 100 };
    let base = plant_of_size(140);
    let (nc, ny) = (base.n_inputs(), base.n_outputs());
    let best = KernelKind::best();
    let mut kinds = vec![best];
    if best != KernelKind::Baseline {
        kinds.push(KernelKind::Baseline);
    }
    let mut pb = base.clone();
    pb.set_kernel(KernelKind::Baseline).unwrap();
    let peaks: Vec<Option<f64>> = kinds.iter().map(|&k| fma_peak_per_ns(k, rounds * 2)).collect();
    println!(
        "| kernel | K | batch step | per run | [Φ Γ] product alone, per run | single step (same kernel) | per run / single | single step (baseline) | per run / baseline single | roof per run | per run / roof | 0.3 × single | 0.3 × single reachable |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (&kind, peak) in kinds.iter().zip(&peaks) {
        let mut p = base.clone();
        p.set_kernel(kind).unwrap();
        let mut ys = vec![0.0; ny];
        for k in [1usize, 8, 16, 32, 64] {
            let mut b = BatchPlant::new(&p, k);
            let mut single = p.clone();
            let mut single_base = pb.clone();
            let mut u = vec![0.0; nc * k];
            let mut y = vec![0.0; ny * k];
            let mut out = vec![StepOutcome::Ok; k];
            let (mut t_b, mut t_s, mut t_0, mut t_g) = (f64::MAX, f64::MAX, f64::MAX, f64::MAX);
            let mut s = 0u64;
            // The state product alone, on the batch's own packing.
            let kern = GemvKernel::new(kind).unwrap();
            let (rows_g, _, cols) = b.product_shape();
            let packed = kern.pack(p.state_update_matrix(), rows_g, cols);
            let zb: Vec<f64> = (0..cols * k).map(|i| 1e-3 * (i as f64).sin()).collect();
            let mut xb = vec![0.0; rows_g * k];
            for _ in 0..rounds {
                t_g = t_g.min(min_ns(1, (400 / k).max(4), || {
                    kern.gemm(&mut xb, black_box(&packed), black_box(&zb), k);
                    black_box(&xb);
                }));
                t_b = t_b.min(min_ns(1, (400 / k).max(4), || {
                    s += 1;
                    for (i, v) in u.iter_mut().enumerate() {
                        *v = 0.01 * (((s >> 9) + i as u64) & 1) as f64;
                    }
                    b.step(black_box(&u), &[], &mut y, &mut out);
                    black_box(&y);
                }));
                for (pl, t) in [(&mut single, &mut t_s), (&mut single_base, &mut t_0)] {
                    *t = t.min(min_ns(1, 400, || {
                        s += 1;
                        let uu = [0.01 * ((s >> 9) & 1) as f64, 0.0, -0.005];
                        black_box(pl.step(black_box(&uu), &mut ys));
                    }));
                }
            }
            let per = t_b / k as f64;
            // FMA instructions one batched step issues: every row of both products times every
            // column, once per vector of runs (a partial vector is a whole instruction).
            let lanes = match kind {
                KernelKind::Avx512 => 8,
                KernelKind::Avx2Fma => 4,
                KernelKind::Baseline => 1,
            };
            // K = 1 is the mat-vec (rows in vectors), K > 1 the batched tiles (runs in vectors).
            let (rows_g, rows_h, cols) = b.product_shape();
            let fmas = if k == 1 {
                (rows_g.div_ceil(lanes) + rows_h.div_ceil(lanes)) * cols
            } else {
                (rows_g + rows_h) * cols * k.div_ceil(lanes)
            } as f64;
            let (roof, vs_roof) = match peak {
                Some(pk) => {
                    let r = fmas / pk / k as f64;
                    (format!("{r:.0}"), format!("{:.2}", per / r))
                }
                None => ("-".into(), "-".into()),
            };
            let target = 0.3 * t_s;
            let reachable = match peak {
                Some(pk) => {
                    let r = fmas / pk / k as f64;
                    if target >= r {
                        format!("yes (roof {:.2} × single)", r / t_s)
                    } else {
                        format!("no: below the roof ({:.2} × single)", r / t_s)
                    }
                }
                None => "-".into(),
            };
            println!(
                "| {} | {k} | {t_b:.0} | {per:.0} | {:.0} | {t_s:.0} | {:.2} | {t_0:.0} | {:.2} | {roof} | {vs_roof} | {target:.0} | {reachable} |",
                kind.name(),
                t_g / k as f64,
                per / t_s,
                per / t_0
            );
        }
    }
    let (rows_g, rows_h, nz) = BatchPlant::new(&base, 1).product_shape();
    println!("\nbatch step = [Φ Γ]·[X; U] (n × K, one blocked product) + clamps + guard per run + dense rows of [C D]·[X⁺; U].");
    for (&kind, peak) in kinds.iter().zip(&peaks) {
        if let Some(pk) = peak {
            let (w, lanes) = if kind == KernelKind::Avx512 { ("_mm512_fmadd_pd", 8) } else { ("_mm256_fmadd_pd", 4) };
            println!(
                "\nroof ({}): the FMA peak, {pk:.2} FMA instructions per ns ({:.1} double FMAs per ns), measured in this run by {FMA_CHAINS} independent {w} chains (no loads; min over {} bursts of 20000 rounds). Per-run floor = the FMA instructions the batched step issues, / K / peak: for K > 1 the rows of both products ({rows_g} of [Φ Γ] + {rows_h} dense of [C D]) × {nz} columns × ⌈K / {lanes}⌉ run vectors; for K = 1 (the mat-vec) ⌈rows / {lanes}⌉ row vectors of each product × {nz} columns. 0.3 × single is reachable only if it is at or above that floor; the floor leaves out the per-run clamps, divergence test and output map.",
                kind.name(),
                pk * lanes as f64,
                rounds * 2,
            );
        }
    }
}

fn thread_cpu_ns() -> u64 {
    // SAFETY: getrusage fills the struct; RUSAGE_THREAD is Linux's per-thread usage.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1_000;
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn paced_run(rate_hz: f64, ticks: u64, fifo: bool) -> (TimingSummary, RunEnd, Vec<String>) {
    let (t, end, w, _) = paced_run_with(rate_hz, ticks, fifo, WaitStrategy::default());
    (t, end, w)
}

/// A paced run with `wait`; also returns the CPU cost (% of one core).
fn paced_run_with(
    rate_hz: f64,
    ticks: u64,
    fifo: bool,
    wait: WaitStrategy,
) -> (TimingSummary, RunEnd, Vec<String>, f64) {
    let syn = synthetic_aircraft(14, 15, &["elevator", "aileron", "rudder"], 7);
    // The built-in spec at `rate_hz` (the same override path as `aeroplant run --rate`), with the
    // wait strategy and real-time setup under test.
    let spec = builtin_with(&Overrides { rate_hz: Some(rate_hz), ..Default::default() }).unwrap();
    let p = spec.build_plant(&syn.model).unwrap();
    let settings = RuntimeSettings {
        mode: Mode::FreeRunning,
        wait,
        realtime: RealtimeSettings { sched_fifo: fifo, mlockall: fifo, ..Default::default() },
        apply_realtime: false,
        ..spec.runtime_settings()
    };
    let mut rt = Runtime::new(p, settings, MonotonicClock).unwrap();
    let stop = AtomicBool::new(false);
    let (cpu0, wall0) = (thread_cpu_ns(), Instant::now());
    let rep = rt.run(
        &mut Io { commands: &mut NoCommands, states: &mut NullSink, control: &mut NoControl },
        &stop,
        Some(ticks),
    );
    let cpu = (thread_cpu_ns() - cpu0) as f64 / wall0.elapsed().as_nanos().max(1) as f64 * 100.0;
    (rep.status.timing, rep.end, rep.warnings, cpu)
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1e3)
}

fn lateness_table(a: &Args) {
    println!("\n## Pacing lateness, free-running, n = 60 plant, no transports (µs)\n");
    println!(
        "| wait | rate | ticks | p50 | p90 | p99 | p99.9 | max | deadline misses (ratio) | of which host stalls | overruns | compute p50 / p99 | CPU % of a core |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for &wait in &a.waits {
        let wait = match wait {
            WaitStrategy::SleepSpin { margin_ns } => {
                WaitStrategy::SleepSpin { margin_ns: a.margin_ns.unwrap_or(margin_ns) }
            }
            WaitStrategy::Slices { .. } => WaitStrategy::Slices { slice_ns: a.slice_ns },
            WaitStrategy::SlicesSpin { margin_ns, .. } => {
                WaitStrategy::SlicesSpin { slice_ns: a.slice_ns, margin_ns: a.margin_ns.unwrap_or(margin_ns) }
            }
            w => w,
        };
        for &rate in &a.rates {
            let default_ticks = if a.quick { (rate * 0.3) as u64 } else { (rate * 2.0) as u64 };
            let ticks = a.ticks.unwrap_or(default_ticks);
            let (t, _end, _, cpu) = paced_run_with(rate, ticks, a.fifo, wait);
            let l = t.lateness_ns;
            let name = match wait {
                WaitStrategy::Sleep => "sleep".to_string(),
                WaitStrategy::SleepSpin { margin_ns } => format!("sleep-spin {} µs", margin_ns / 1000),
                WaitStrategy::Slices { slice_ns } => format!("slices {} µs", slice_ns / 1000),
                WaitStrategy::SlicesSpin { slice_ns, .. } => {
                    let period_ns = (1e9 / rate).round() as u64;
                    format!("slices {} µs + spin {} µs", slice_ns / 1000, wait.spin_margin_ns(period_ns) / 1000)
                }
            };
            println!(
                "| {name} | {} kHz | {} | {} | {} | {} | {} | {} | {} ({:.3} %) | {} | {} | {} / {} | {cpu:.1} |",
                rate / 1000.0,
                t.ticks,
                us(l.p50),
                us(l.p90),
                us(l.p99),
                us(l.p999),
                us(l.max),
                t.deadline_misses,
                t.deadline_misses as f64 / t.ticks.max(1) as f64 * 100.0,
                t.host_stall_misses,
                t.overruns,
                us(t.compute_ns.p50),
                us(t.compute_ns.p99)
            );
        }
    }
}

fn max_rate_table(a: &Args) {
    println!("\n## Highest free-running rate with zero deadline misses (n = 60; window per rate)\n");
    let window_s = if a.quick { 0.2 } else { 0.5 };
    println!("| rate | ticks | misses | miss ratio | overruns | lateness p99 (µs) | max (µs) |");
    println!("|---|---|---|---|---|---|---|");
    let budget = Instant::now();
    let mut zero_ok: Option<f64> = None;
    let mut first_bad: Option<f64> = None;
    let mut tol_ok: Option<f64> = None;
    let row = |rate: f64| -> (u64, f64) {
        let ticks = ((rate * window_s) as u64).max(500);
        let (t, _, _) = paced_run(rate, ticks, a.fifo);
        let ratio = t.deadline_misses as f64 / t.ticks.max(1) as f64;
        println!(
            "| {:.1} kHz | {} | {} | {:.2e} | {} | {} | {} |",
            rate / 1e3,
            t.ticks,
            t.deadline_misses,
            ratio,
            t.overruns,
            us(t.lateness_ns.p99),
            us(t.lateness_ns.max)
        );
        (t.deadline_misses, ratio)
    };
    // Ladder (bounded: stops at > 5 % misses or after ~20 s).
    for rate in [1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5, 2e5] {
        if budget.elapsed().as_secs_f64() > 20.0 {
            break;
        }
        let (misses, ratio) = row(rate);
        if misses == 0 && first_bad.is_none() {
            zero_ok = Some(rate);
        } else if first_bad.is_none() {
            first_bad = Some(rate);
        }
        if ratio <= 1e-3 {
            tol_ok = Some(rate);
        }
        if ratio > 0.05 {
            break;
        }
    }
    // Bisect a little between the last zero-miss rate and the first rate with a miss.
    if let (Some(mut lo), Some(mut hi)) = (zero_ok, first_bad) {
        for _ in 0..3 {
            if budget.elapsed().as_secs_f64() > 30.0 {
                break;
            }
            let mid = (lo * hi).sqrt().round();
            if row(mid).0 == 0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        zero_ok = Some(lo);
    }
    match zero_ok {
        Some(r) => println!("\nHighest rate with zero misses in its {window_s} s window: {:.1} kHz", r / 1e3),
        None => println!("\nNo rate had zero misses in its {window_s} s window (even 1 kHz): the multi-ms stalls come from the host (see max)."),
    }
    if let Some(r) = tol_ok {
        println!("Highest rate with ≤ 0.1 % missed deadlines: {:.1} kHz", r / 1e3);
    }
}

fn main() {
    let a = args();
    println!("# aeroplant bench_plant");
    println!("\nmachine: {}", aeroplant::bench_util::machine());
    println!("build: {}", profile());
    if !a.lateness_only {
        step_cost_table(a.quick);
        batch_table(a.quick);
    }
    if a.step_only {
        return;
    }
    if a.fifo {
        let rep = apply_realtime(&RealtimeSettings { sched_fifo: true, mlockall: true, ..Default::default() });
        println!("realtime: applied {:?}", rep.applied);
        if let Some(w) = rep.warning {
            println!("realtime: warning: {w}");
        }
    } else {
        println!("realtime: SCHED_OTHER (pass --fifo for SCHED_FIFO 80 + mlockall)");
    }
    lateness_table(&a);
    if !a.lateness_only {
        max_rate_table(&a);
    }
}
