//! Campaign throughput benchmark: the same turbulence campaign of the bundled male-uav model
//! (aeroelastic, 6 elastic modes, moderate Dryden turbulence, 1 kHz) through `aeroplant
//! campaign`'s own code, with 1 job and with one job per core, each in lockstep blocks (`--batch`
//! default) and one run at a time (`--batch 1`), all in the same process and interleaved over
//! the repeats, so the figures share the machine's load; prints runs/s, steps/s (the best
//! repeat), the speed-ups and whether the tables are byte-identical.
//!
//! `cargo run --release --bin bench_campaign -- [--runs N] [--duration S] [--repeats R] [--full]`
//!
//! * `--runs N`: runs per campaign (default 64).
//! * `--duration S`: simulated seconds per run (default 5).
//! * `--repeats R`: timings per configuration, the minimum is shown (default 3).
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
    repeats: usize,
    full: bool,
}

fn args() -> Result<Args> {
    let mut a = Args { runs: 64, duration_s: 5.0, repeats: 3, full: false };
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        match x.as_str() {
            "--runs" => a.runs = it.next().unwrap_or_default().parse()?,
            "--duration" => a.duration_s = it.next().unwrap_or_default().parse()?,
            "--repeats" => a.repeats = it.next().unwrap_or_default().parse::<usize>()?.max(1),
            "--full" => a.full = true,
            other => bail!("unknown argument {other} (--runs N, --duration S, --repeats R, --full)"),
        }
    }
    Ok(a)
}

/// One timed campaign: (wall seconds, the table's bytes).
fn campaign(spec: &Path, dir: &Path, jobs: usize, batch: usize) -> Result<(f64, Vec<u8>)> {
    let _ = std::fs::remove_dir_all(dir);
    let a = CampaignArgs {
        spec: spec.to_path_buf(),
        output: Some(dir.to_path_buf()),
        jobs: Some(jobs),
        shard: None,
        record: false,
        list: false,
        batch: Some(batch),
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
    let k = aeroplant::defaults::CAMPAIGN_BATCH_RUNS;
    let configs: Vec<(usize, usize)> = [1, cores].into_iter().flat_map(|j| [(j, 1), (j, k)]).collect();
    let mut best = vec![f64::MAX; configs.len()];
    let mut tables: Vec<Vec<u8>> = vec![Vec::new(); configs.len()];
    for _ in 0..a.repeats {
        for (c, &(jobs, batch)) in configs.iter().enumerate() {
            let (wall, table) = campaign(&sp, &dir.join(format!("j{jobs}-b{batch}")), jobs, batch)?;
            best[c] = best[c].min(wall);
            tables[c] = table;
        }
    }
    println!("| jobs | --batch | wall (s, min of {}) | runs/s | steps/s | batched / --batch 1 throughput |", a.repeats);
    println!("|---|---|---|---|---|---|");
    for (c, &(jobs, batch)) in configs.iter().enumerate() {
        let rate = a.runs as f64 / best[c];
        let gain = if batch == 1 { "1".to_string() } else { format!("{:.2}x", best[c - 1] / best[c]) };
        println!("| {jobs} | {batch} | {:.3} | {rate:.2} | {:.3e} | {gain} |", best[c], rate * steps_per_run);
    }
    let same = tables.iter().all(|t| *t == tables[0]);
    println!(
        "\nspeed-up, {cores} jobs over 1: {:.2}x (--batch 1), {:.2}x (--batch {k}); tables byte-identical: {}; loadavg after: {}",
        best[0] / best[2],
        best[1] / best[3],
        if same { "yes" } else { "NO" },
        std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim()
    );
    if a.full {
        let sp = spec(&dir, &model, 1000, 60.0)?;
        let (wall, _) = campaign(&sp, &dir.join("full"), cores, k)?;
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
