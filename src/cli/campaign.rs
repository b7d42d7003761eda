//! `aeroplant campaign SPEC.toml [-o DIR] [--jobs N] [--shard i/N] [--record] [--list]` (a
//! Monte-Carlo campaign of offline runs on every core, resumable) and
//! `aeroplant campaign-merge DIR... -o OUT` (the shards' tables joined). The campaign itself
//! (spec, runs, statistics, directory, shards) is `crate::campaign`; this wires each run to the
//! path `aeroplant simulate` takes ([`simulate::simulate_built`] on a clone of the plant
//! [`simulate::build_plant`] builds), so a run is bit-identical to the `simulate` invocation it
//! stands for, and binds the example controller for closed-loop runs.

use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::{anyhow, bail, Result};
use clap::Args;

use super::simulate::{self, SimOptions};
use crate::campaign::progress::{Progress, Style};
use crate::campaign::runs::{self, Run};
use crate::campaign::shard::Shard;
use crate::campaign::spec::{self as cspec, Controller};
use crate::campaign::store::{Manifest, Store};
use crate::campaign::summary::Columns;
use crate::campaign::{exec, table, CampaignError};
use crate::plant::batch::BatchPlant;
use crate::plant::StepOutcome;
use crate::runtime::record::{write_rows, RecordLayout};
use crate::runtime::simulate::{RunSteps, SimError, SimOutput};

/// Test aid: stop after this many runs (as if the campaign were killed), to test resuming.
pub const MAX_RUNS_ENV: &str = "AEROPLANT_CAMPAIGN_MAX_RUNS";

#[derive(Args, Debug)]
pub struct CampaignArgs {
    /// Campaign spec (TOML: model, config, run tables; docs/campaigns.md).
    pub spec: PathBuf,
    /// Results directory (campaign.txt, rows/, runs/, results.csv). Default: campaign-<spec
    /// file stem> in the current directory.
    #[arg(short = 'o', long, value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Runs in parallel. Default: one per available core.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Run only share i of N (1-based): the runs j (0-based campaign order) with j mod N = i - 1.
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// Also write each run's recording to DIR/runs/<id>.csv, as `aeroplant simulate -o` writes it.
    #[arg(long)]
    pub record: bool,
    /// Print the runs (id, kind, controller, the equivalent `aeroplant simulate` arguments) and exit.
    #[arg(long)]
    pub list: bool,
    /// Runs each job steps in lockstep through one batched plant (1: one run at a time).
    /// Default: 16 with one job, 1 with more (measured, docs/campaigns.md).
    #[arg(long, value_name = "K")]
    pub batch: Option<usize>,
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The finished campaign directories to join (e.g. the shards').
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Directory for the merged table (results.csv and its campaign.txt).
    #[arg(short = 'o', long, value_name = "OUT")]
    pub output: PathBuf,
}

/// One line per run for `--list`.
fn list(spec: &cspec::CampaignSpec, runs: &[Run]) -> String {
    let mut s = String::new();
    for r in runs {
        let sim = match (r.simulate_args(spec), &r.condition) {
            (Some(a), _) => format!("aeroplant simulate {}", a.join(" ")),
            (None, Some((_, c))) => format!("closed loop ({}) at {c}: no simulate equivalent", r.controller.as_str()),
            (None, None) => format!("closed loop ({}): no simulate equivalent", r.controller.as_str()),
        };
        s.push_str(&format!("{}\t{}\t{}\t{sim}\n", r.id, r.kind, r.set));
    }
    s
}

fn max_runs() -> Result<Option<usize>> {
    match std::env::var(MAX_RUNS_ENV) {
        Ok(v) => Ok(Some(v.trim().parse().map_err(|_| anyhow!("{MAX_RUNS_ENV}: '{v}' is not a count"))?)),
        Err(_) => Ok(None),
    }
}

/// `aeroplant campaign`.
pub fn run_campaign(args: &CampaignArgs) -> Result<String> {
    let spec = cspec::load(&args.spec)?;
    let file = spec.source.display().to_string();
    let runs = runs::expand(&spec)?;
    if args.list {
        return Ok(list(&spec, &runs));
    }
    if args.batch == Some(0) {
        bail!("--batch: must be >= 1");
    }
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let jobs = match args.jobs {
        Some(0) => bail!("--jobs: must be >= 1"),
        Some(j) => j,
        None => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    };
    let base = SimOptions {
        config: spec.config.as_deref(),
        rate_hz: spec.rate_hz,
        allow_unstable: spec.allow_unstable,
        gusts: &[],
        turbulence: None,
        schedule: None,
    };
    let (art, cfg, own) = simulate::build_plant(&spec.model, &base)?;
    // The plant of each flight condition: the model the artifact's family gives there (what
    // `aeroplant assemble --at` writes); without conditions, the artifact's own.
    let plants: Vec<crate::plant::DiscretePlant> = match spec.conditions.is_empty() {
        true => vec![own],
        false => spec.conditions.iter().map(|c| plant_at(&spec, &art, &cfg, c)).collect::<Result<_>>()?,
    };
    let cond_of = |r: &Run| r.condition.as_ref().map_or(0, |c| c.0);
    for (ci, p) in plants.iter().enumerate() {
        let at: Vec<Run> = runs.iter().filter(|r| cond_of(r) == ci).cloned().collect();
        runs::check(&spec, &at, p)?;
    }
    let plant = &plants[0];
    let names: Vec<String> = plant.outputs_signals().iter().map(|s| s.name.clone()).collect();
    let columns = Columns::new(&names, &spec.exceedance, &file)?;
    let header = table::header(&columns.names());
    // The example law bound to each condition's plant (its trim).
    let laws: Vec<Option<aeroplant_law::ControlLaw>> = match runs.iter().any(|r| r.controller == Controller::Example) {
        false => plants.iter().map(|_| None).collect(),
        true => plants
            .iter()
            .map(|p| example_law(p, &names).map(Some).map_err(|e| anyhow!("{file}: controller: example: {e}")))
            .collect::<Result<_>>()?,
    };
    let hash = runs::campaign_hash(&spec, &runs)?;
    let dir = match &args.output {
        Some(d) => d.clone(),
        None => PathBuf::from(format!(
            "campaign-{}",
            args.spec.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
        )),
    };
    let store = Store::open(&dir, &Manifest { hash, runs: runs.len(), shard })?;
    let mine: Vec<&Run> = runs.iter().filter(|r| shard.is_none_or(|s| s.contains(r.index))).collect();
    let todo: Vec<&Run> = mine.iter().copied().filter(|r| !store.is_done(&r.id)).collect();
    let layout = RecordLayout::from_plant(plant, &cfg.plant_id);
    let progress = Mutex::new(Progress::new(Style::for_stderr(), todo.len()));
    let fail = |run: &Run, e: anyhow::Error| CampaignError::Run { id: run.id.clone(), message: format!("{e:#}") };
    // A run's plan on its own clone of the plant, as `simulate` sets it up.
    let plan = |run: &Run| -> Result<(crate::plant::DiscretePlant, simulate::RunPlan<'static>, u64), CampaignError> {
        let p = plants[cond_of(run)].clone();
        let opts = SimOptions { gusts: run.gust.as_slice(), turbulence: run.turbulence.as_deref(), ..base };
        let n_steps = (run.duration_s * cfg.rate_hz).round() as u64;
        let doublets: Vec<String> = run.doublet.iter().cloned().collect();
        let feedback: Option<simulate::Feedback<'static>> = match (run.controller, &laws[cond_of(run)]) {
            (Controller::Example, Some(l)) => {
                let (mut bound, dt_s) = (l.clone(), p.dt_s());
                Some(Box::new(move |_k: u64, y: &[f64], out: &mut [f64]| {
                    bound.step(y, &aeroplant_law::References::default(), dt_s, out);
                }))
            }
            _ => None,
        };
        let plan = simulate::plan_run(&spec.model, &art, &cfg, &p, &opts, run.input.as_deref(), &doublets, feedback)
            .map_err(|e| fail(run, e))?;
        Ok((p, plan, n_steps))
    };
    // A finished run: its recording and its row.
    let write = |run: &Run, sim: &crate::runtime::simulate::SimOutput| -> Result<(), CampaignError> {
        if args.record {
            let path = store.recording_path(&run.id)?;
            write_rows(Some(&path), None, &layout, &sim.rows).map_err(|e| fail(run, e.into()))?;
        }
        let line = table::row(run, sim, &columns.cells(&sim.rows));
        store.write_row(&run.id, &header, &line)
    };
    let one = |i: usize| -> Result<(), CampaignError> {
        let run = todo[i];
        let (mut p, plan, n_steps) = plan(run)?;
        let s = simulate::simulate_planned(&mut p, plan, n_steps).map_err(|e| fail(run, e))?;
        write(run, &s.sim)
    };
    // A schedule moves the model during a run: such runs cannot share one batched plant.
    // Every run of a block holds its rows until it ends: at most K runs, and no more than the
    // memory budget of a job's block allows for the longest run.
    let longest = todo.iter().map(|r| (r.duration_s * cfg.rate_hz).round() as u64).max().unwrap_or(0);
    let row_bytes = 8 * (plant.n_outputs() + plant.n_inputs()) + crate::defaults::CAMPAIGN_ROW_OVERHEAD_BYTES;
    let fit = crate::defaults::CAMPAIGN_BATCH_MEMORY_BYTES / (longest.max(1) as usize * row_bytes).max(1);
    let batch = args.batch.unwrap_or_else(|| crate::defaults::campaign_batch_runs(jobs)).min(fit).max(1);
    // Runs at different conditions fly different models: they do not share a batched plant.
    let lockstep = batch > 1 && cfg.schedule.is_none() && plants.len() == 1;
    let computed = if lockstep {
        exec::run_workers(todo.len(), jobs, max_runs()?, &progress, |q| {
            lockstep_worker(
                q,
                plant,
                batch,
                |i| plan(todo[i]),
                |i, sim| write(todo[i], sim),
                |i, e| fail(todo[i], e.into()),
            )
        })?
    } else {
        exec::run_parallel(todo.len(), jobs, max_runs()?, &progress, one)?
    };
    progress.lock().unwrap_or_else(|p| p.into_inner()).finish();
    let already = mine.len() - todo.len();
    if computed < todo.len() {
        bail!(
            "stopped after {computed} of {} runs to do ({MAX_RUNS_ENV}); run again with the same spec and -o {} to resume",
            todo.len(),
            dir.display()
        );
    }
    let out = store.assemble(mine.iter().map(|r| r.id.as_str()), &header)?;
    let what = shard.map(|s| format!(", shard {s} of {} runs", runs.len())).unwrap_or_default();
    Ok(format!(
        "wrote {} ({} runs{what}: {computed} run now on {jobs} jobs, {already} already done)\n",
        out.display(),
        mine.len()
    ))
}

/// One worker of a lockstep campaign: up to K runs (K = `batch`, at most the worker's share of
/// the queue, so every core gets runs) in the slots of one [`BatchPlant`], stepped together.
/// Each slot's run is planned on its own clone of the plant (its gust angles at t = 0 set) and
/// loaded into the slot; every step each run's [`RunSteps`] gives its held command and gust
/// rates, the batch steps them all, and each run records its outputs. A run that ends (its
/// last step, a divergence, an invalid command) leaves its slot, which the next run of the
/// queue takes, so runs of different length and kind share a block; when the queue is empty
/// the slots run dry and the products stop at the last slot in use. Every run is bit for bit
/// what it is alone ([`BatchPlant`]'s runs are the single plant's, the rest is the same
/// [`RunSteps`]).
fn lockstep_worker<'f>(
    q: &exec::Queue<'_>,
    plant: &crate::plant::DiscretePlant,
    batch: usize,
    plan: impl Fn(usize) -> Result<(crate::plant::DiscretePlant, simulate::RunPlan<'f>, u64), CampaignError>,
    write: impl Fn(usize, &SimOutput) -> Result<(), CampaignError>,
    fail: impl Fn(usize, SimError) -> CampaignError,
) {
    type Steps<'f> = RunSteps<simulate::RunCommands<'f>, crate::plant::GustInput>;
    let k = batch.min(q.len().div_ceil(q.jobs())).max(1);
    let mut b = BatchPlant::new(plant, k);
    let (nc, ng, ny) = (plant.n_inputs(), plant.gusts().len(), plant.n_outputs());
    let (mut u, mut g, mut y) = (vec![0.0; nc * k], vec![0.0; ng * k], vec![0.0; ny * k]);
    let mut outcomes = vec![StepOutcome::Ok; k];
    let mut slots: Vec<Option<(usize, Steps<'f>)>> = (0..k).map(|_| None).collect();
    let (trim, dt_s) = (plant.trim_command().to_vec(), plant.dt_s());
    let mut open = true;
    loop {
        for (c, slot) in slots.iter_mut().enumerate() {
            while slot.is_none() && open {
                let Some(i) = q.take() else {
                    open = false;
                    break;
                };
                match plan(i) {
                    Ok((mut p, plan, n_steps)) => {
                        let steps = RunSteps::start(&mut p, plan.commands, n_steps, plan.gust);
                        if steps.is_done() {
                            q.finish(i, write(i, &steps.finish()));
                            continue;
                        }
                        b.load(c, &p);
                        *slot = Some((i, steps));
                    }
                    Err(e) => q.finish(i, Err(e)),
                }
            }
            if slot.is_none() {
                b.park(c);
            }
        }
        if slots.iter().all(Option::is_none) {
            return;
        }
        for (c, slot) in slots.iter_mut().enumerate() {
            let Some((i, steps)) = slot else { continue };
            match steps.next(&trim, dt_s) {
                Ok((cmd, rates)) => {
                    u[c * nc..(c + 1) * nc].copy_from_slice(cmd);
                    let gc = &mut g[c * ng..(c + 1) * ng];
                    // no gust input: zero rates, as the single plant steps without one
                    if rates.is_empty() {
                        gc.fill(0.0);
                    } else {
                        gc.copy_from_slice(rates);
                    }
                }
                Err(e) => {
                    q.finish(*i, Err(fail(*i, e)));
                    *slot = None;
                    b.park(c);
                }
            }
        }
        b.step(&u, &g, &mut y, &mut outcomes);
        for (c, slot) in slots.iter_mut().enumerate() {
            let Some((_, steps)) = slot else { continue };
            steps.record(outcomes[c], &y[c * ny..(c + 1) * ny]);
            if steps.is_done() {
                let (i, steps) = slot.take().expect("the slot holds a run");
                q.finish(i, write(i, &steps.finish()));
                b.park(c);
            }
        }
    }
}

/// The plant at flight condition `c` (a spec `conditions` entry, an `assemble --at` point): the
/// model the artifact's family gives there, with the campaign's plant config.
fn plant_at(
    spec: &cspec::CampaignSpec,
    art: &crate::artifact::ModelArtifact,
    cfg: &crate::config::PlantSpec,
    c: &str,
) -> Result<crate::plant::DiscretePlant> {
    let (file, model) = (spec.source.display(), spec.model.display());
    let fam = art.family.as_ref().ok_or_else(|| {
        anyhow!(
            "{file}: conditions: the model artifact {model} has no model family (assemble it again with this version)"
        )
    })?;
    let cond = crate::envelope::point::PointSpec::parse(c)
        .and_then(|p| p.resolve(&fam.case.flight))
        .map_err(|e| anyhow!("{file}: conditions: '{c}': {e}"))?;
    let at = fam.at(&cond).map_err(|e| anyhow!("{file}: conditions: '{c}': {e}"))?;
    for w in &at.warnings {
        eprintln!("aeroplant: at {c}: {w}");
    }
    let plant =
        cfg.build_plant(&at.assembled.model).map_err(|e| anyhow!("{}", e.naming(&format!("{model} at {c}"))))?;
    if let Some(w) = crate::plant::stability::warning_line(plant.unstable_modes()) {
        eprintln!("at {c}: {w}");
    }
    Ok(plant)
}

/// The example controller bound to the plant's outputs and surfaces.
fn example_law(plant: &crate::plant::DiscretePlant, names: &[String]) -> Result<aeroplant_law::ControlLaw> {
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let surfaces: Vec<aeroplant_law::SurfaceSpec> = plant
        .surfaces()
        .iter()
        .zip(plant.actuators())
        .map(|(s, a)| aeroplant_law::SurfaceSpec {
            name: s.clone(),
            min_rad: a.limits.min,
            max_rad: a.limits.max,
            trim_rad: a.trim,
        })
        .collect();
    aeroplant_law::ControlLaw::new(aeroplant_law::Gains::bundled(), &refs, &surfaces)
}

/// `aeroplant campaign-merge`.
pub fn run_merge(args: &MergeArgs) -> Result<String> {
    let (path, n) = crate::campaign::merge::merge(&args.dirs, &args.output)?;
    Ok(format!("wrote {} ({n} runs from {} directories)\n", path.display(), args.dirs.len()))
}
