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
use crate::runtime::record::{write_rows, RecordLayout};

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
        let sim = match r.simulate_args(spec) {
            Some(a) => format!("aeroplant simulate {}", a.join(" ")),
            None => format!("closed loop ({}): no simulate equivalent", r.controller.as_str()),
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
    let (art, cfg, plant) = simulate::build_plant(&spec.model, &base)?;
    runs::check(&spec, &runs, &plant)?;
    let names: Vec<String> = plant.outputs_signals().iter().map(|s| s.name.clone()).collect();
    let columns = Columns::new(&names, &spec.exceedance, &file)?;
    let header = table::header(&columns.names());
    let law = match runs.iter().any(|r| r.controller == Controller::Example) {
        false => None,
        true => Some(example_law(&plant, &names).map_err(|e| anyhow!("{file}: controller: example: {e}"))?),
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
    let layout = RecordLayout::from_plant(&plant, &cfg.plant_id);
    let progress = Mutex::new(Progress::new(Style::for_stderr(), todo.len()));
    let one = |i: usize| -> Result<(), CampaignError> {
        let run = todo[i];
        let fail = |e: anyhow::Error| CampaignError::Run { id: run.id.clone(), message: format!("{e:#}") };
        let mut p = plant.clone();
        let opts = SimOptions { gusts: run.gust.as_slice(), turbulence: run.turbulence.as_deref(), ..base };
        let n_steps = (run.duration_s * cfg.rate_hz).round() as u64;
        let doublets: Vec<String> = run.doublet.iter().cloned().collect();
        let mut bound = law.clone();
        let dt_s = p.dt_s();
        let mut closed = |_k: u64, y: &[f64], out: &mut [f64]| {
            if let Some(l) = bound.as_mut() {
                l.step(y, &aeroplant_law::References::default(), dt_s, out);
            }
        };
        let feedback: Option<simulate::Feedback<'_>> = match run.controller {
            Controller::None => None,
            Controller::Example => Some(&mut closed),
        };
        let s = simulate::simulate_built(
            &spec.model,
            &art,
            &cfg,
            &mut p,
            &opts,
            run.input.as_deref(),
            &doublets,
            n_steps,
            feedback,
        )
        .map_err(fail)?;
        if args.record {
            let path = store.recording_path(&run.id)?;
            write_rows(Some(&path), None, &layout, &s.sim.rows).map_err(|e| fail(e.into()))?;
        }
        let line = table::row(run, &s.sim, &columns.cells(&s.sim.rows));
        store.write_row(&run.id, &header, &line)
    };
    let computed = exec::run_parallel(todo.len(), jobs, max_runs()?, &progress, one)?;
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
