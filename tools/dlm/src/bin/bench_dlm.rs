//! Timing of the DLM on a panel model (default: the male-uav case, 736 panels × 14 k), split
//! into geometry, steady VLM, kernel evaluation and AIC inversion per k, with the peak memory
//! (VmHWM) and the threads used.
//!
//! `bench_dlm [PANELS.json] [--threads N] [--parabolic] [--laschka] [--solve-only NRHS]`
//!
//! `--solve-only NRHS` times `Q_jj · W` for NRHS right-hand sides from the LU factors (the
//! `--generalize` path) instead of forming the inverse.

use std::path::PathBuf;
use std::time::Instant;

use aeroplant_dlm::{parallel, Aic, AicOptions, IntegralApprox, PanelFile, SpanwiseFit};
use nalgebra::{Complex, DMatrix};

fn vm_hwm_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() {
    let mut path = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cases/male-uav/dlm/panels.json"));
    let mut opts = AicOptions::default();
    let mut solve_only: Option<usize> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => opts.threads = args.next().and_then(|v| v.parse().ok()).expect("--threads N"),
            "--parabolic" => opts.spanwise = SpanwiseFit::Parabolic,
            "--laschka" => opts.approx = IntegralApprox::Laschka,
            "--solve-only" => solve_only = Some(args.next().and_then(|v| v.parse().ok()).expect("--solve-only NRHS")),
            "-h" | "--help" => {
                println!("bench_dlm [PANELS.json] [--threads N] [--parabolic] [--laschka] [--solve-only NRHS]");
                return;
            }
            p => path = PathBuf::from(p),
        }
    }
    let t0 = Instant::now();
    let label = path.display().to_string();
    let pf = PanelFile::read(&path).unwrap_or_else(|e| panic!("{e}"));
    let set = pf.panel_set(&label).unwrap_or_else(|e| panic!("{e}"));
    let t_geom = t0.elapsed();
    let mach = pf.mach.unwrap_or(0.0);
    let b = pf.b_ref_semichord.unwrap_or(1.0);
    let ks = pf.k.clone().unwrap_or_else(|| vec![0.0, 0.1, 0.5, 1.0]);
    let aic = Aic::new(&set, mach, b, opts).unwrap_or_else(|e| panic!("{e}"));
    let threads = parallel::threads(opts.threads);
    println!("# bench_dlm: {} ({} panels), Mach {mach}, b = {b} m, {} k values", label, set.len(), ks.len());
    println!(
        "# options: {:?} spanwise, {:?} integrals, {threads} threads, {}",
        opts.spanwise,
        opts.approx,
        match solve_only {
            Some(m) => format!("solve for {m} right-hand sides (LU, no inverse)"),
            None => "full inverse Q_jj = -A^-1".to_string(),
        }
    );
    println!("geometry (read + validate)  {:>9.3} s", t_geom.as_secs_f64());
    println!("steady VLM                  {:>9.3} s", aic.steady_time.as_secs_f64());
    println!("{:>8} {:>12} {:>12} {:>12}", "k", "kernel [s]", "solve [s]", "total [s]");
    let (mut sk, mut ss) = (0.0, 0.0);
    for &k in &ks {
        let timing = match solve_only {
            Some(m) => {
                let rhs = DMatrix::from_fn(set.len(), m, |i, j| Complex::new(((i + j) % 7) as f64, 0.0));
                aic.qjj_times_timed(k, &rhs).unwrap_or_else(|e| panic!("{e}")).1
            }
            None => aic.qjj_timed(k).unwrap_or_else(|e| panic!("{e}")).1,
        };
        let (a, s) = (timing.kernel.as_secs_f64(), timing.solve.as_secs_f64());
        sk += a;
        ss += s;
        println!("{k:>8} {a:>12.3} {s:>12.3} {:>12.3}", a + s);
    }
    println!("{:>8} {sk:>12.3} {ss:>12.3} {:>12.3}", "sum", sk + ss);
    println!("wall time (all stages)      {:>9.3} s", t0.elapsed().as_secs_f64());
    match vm_hwm_kib() {
        Some(kib) => println!("peak memory (VmHWM)         {:>9.1} MiB", kib as f64 / 1024.0),
        None => println!("peak memory (VmHWM)         n/a"),
    }
    println!("threads                     {threads:>9}");
}
