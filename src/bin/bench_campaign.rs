//! Campaign throughput benchmark: the same turbulence campaign of the bundled male-uav model
//! (aeroelastic, 6 elastic modes, moderate Dryden turbulence, 1 kHz) through `aeroplant
//! campaign`'s own code, with 1 job and with one job per core in the same process, so the two
//! figures share the machine's load; prints runs/s, steps/s, the speed-up and whether the two
//! tables are byte-identical.
//!
//! `cargo run --release --bin bench_campaign -- [--runs N] [--duration S] [--full]`
//!
//! * `--runs N`: runs per campaign (default 8).
//! * `--duration S`: simulated seconds per run (default 10).
//! * `--full`: also time the 1000-run campaign of 60 s runs on every core, end to end (the
//!   plant built, every run, the table assembled; takes minutes).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Result};
use clap::Parser;

use aeroplant::cli::campaign::{run_campaign, CampaignArgs};
use aeroplant::cli::model_args::ModelArgs;

#[derive(Parser)]
struct Model {
    #[command(flatten)]
    model: ModelArgs,
}

struct Args {
    runs: usize,
    duration_s: f64,
    full: bool,
}

fn args() -> Result<Args> {
    let mut a = Args { runs: 8, duration_s: 10.0, full: false };
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        match x.as_str() {
            "--runs" => a.runs = it.next().unwrap_or_default().parse()?,
            "--duration" => a.duration_s = it.next().unwrap_or_default().parse()?,
            "--full" => a.full = true,
            other => bail!("unknown argument {other} (--runs N, --duration S, --full)"),
        }
    }
    Ok(a)
}

/// One timed campaign: (wall seconds, the table's bytes).
fn campaign(spec: &Path, dir: &Path, jobs: usize) -> Result<(f64, Vec<u8>)> {
    let _ = std::fs::remove_dir_all(dir);
    let a = CampaignArgs {
        spec: spec.to_path_buf(),
        output: Some(dir.to_path_buf()),
        jobs: Some(jobs),
        shard: None,
        record: false,
        list: false,
    };
    let t = Instant::now();
    run_campaign(&a)?;
    let wall = t.elapsed().as_secs_f64();
    Ok((wall, std::fs::read(dir.join("results.csv"))?))
}

fn spec(dir: &Path, model: &Path, runs: usize, duration_s: f64) -> Result<PathBuf> {
    let p = dir.join(format!("turbulence-{runs}x{duration_s}.toml"));
    std::fs::write(
        &p,
        format!(
            "model = {:?}\nduration_s = {duration_s:?}\n[[turbulence]]\nmodel = \"dryden\"\nlevel = \"moderate\"\nalt = 300\nseeds = {{ from = 1, count = {runs} }}\n",
            model.display().to_string()
        ),
    )?;
    Ok(p)
}

fn main() -> Result<()> {
    let a = args()?;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let dir = std::env::temp_dir().join(format!("aeroplant-bench-campaign-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let case = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/cases/male-uav");
    let m = Model::parse_from(["model", "--scenario", "aeroelastic", "--elastic", "6"]);
    let (art, _) = aeroplant::cli::export::assemble_artifact(&case, &m.model)?;
    let model = dir.join("male-uav-ae6.json");
    art.write(&model)?;
    println!("# aeroplant bench_campaign\n");
    println!("machine: {}", aeroplant::bench_util::machine());
    println!(
        "model: male-uav aeroelastic, {} states, {} outputs; moderate Dryden turbulence, 1 kHz\n",
        art.model.n_states(),
        art.model.n_outputs()
    );
    let steps_per_run = (a.duration_s * 1000.0).round();
    let sp = spec(&dir, &model, a.runs, a.duration_s)?;
    println!("## Throughput ({} runs of {} s, {} steps each)\n", a.runs, a.duration_s, steps_per_run);
    println!("| jobs | wall (s) | runs/s | steps/s |");
    println!("|---|---|---|---|");
    let mut results = Vec::new();
    for jobs in [1, cores] {
        let (wall, table) = campaign(&sp, &dir.join(format!("j{jobs}")), jobs)?;
        let rate = a.runs as f64 / wall;
        println!("| {jobs} | {wall:.2} | {rate:.2} | {:.3e} |", rate * steps_per_run);
        results.push((wall, table));
    }
    println!(
        "\nspeed-up, {cores} jobs over 1: {:.2}x; tables byte-identical: {}",
        results[0].0 / results[1].0,
        if results[0].1 == results[1].1 { "yes" } else { "NO" }
    );
    if a.full {
        let sp = spec(&dir, &model, 1000, 60.0)?;
        let (wall, _) = campaign(&sp, &dir.join("full"), cores)?;
        println!("\n## 1000 runs of 60 s (6e7 steps), {cores} jobs, end to end\n");
        println!(
            "wall {wall:.1} s: {:.2} runs/s, {:.3e} steps/s (loadavg after: {})",
            1000.0 / wall,
            6e7 / wall,
            std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
