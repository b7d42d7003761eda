//! `aeroplant simulate MODEL (--input CSV | --doublet SURFACE,AMPLITUDE,START,WIDTH) [--gust
//! 1-cos:...] [--turbulence dryden:...] --duration T -o RECORDING` (offline, through the runtime's
//! own step, command validation and gust input; with a gust or turbulence the surfaces may stay
//! at trim) and
//! `aeroplant plot RECORDING --signals q,theta,... -o out.png` (time histories).

use std::path::Path;

use anyhow::{anyhow, bail, Context, Result};

use crate::artifact::ModelArtifact;
use crate::plot::{panels_png, Series};
use crate::runtime::record::{write_rows, RecordLayout};
use crate::runtime::simulate::{CommandSource, Doublet, DoubletInputs, InputTable, Inputs, SimError};

/// Parse `SURFACE,AMPLITUDE,START,WIDTH` (rad, s, s).
pub fn parse_doublet(s: &str) -> Result<Doublet> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        bail!("--doublet: '{s}' is not SURFACE,AMPLITUDE_RAD,START_S,WIDTH_S");
    }
    let num = |i: usize, what: &str| -> Result<f64> {
        let v: f64 = parts[i].parse().map_err(|_| anyhow!("--doublet: {what} '{}' is not a number", parts[i]))?;
        if !v.is_finite() {
            bail!("--doublet: {what} must be finite");
        }
        Ok(v)
    };
    let d = Doublet {
        surface: parts[0].to_string(),
        amplitude_rad: num(1, "amplitude")?,
        start_s: num(2, "start")?,
        width_s: num(3, "width")?,
    };
    if d.start_s < 0.0 || d.width_s <= 0.0 {
        bail!("--doublet: start must be >= 0 and width > 0");
    }
    Ok(d)
}

/// Plant options of `simulate` beyond the model.
pub struct SimOptions<'a> {
    /// `plant.toml` (actuators, limits, rate); None: built-in defaults at 1 kHz.
    pub config: Option<&'a Path>,
    pub rate_hz: Option<f64>,
    pub allow_unstable: bool,
    /// `--gust 1-cos:...` specs, added to the config's `[[gust]]`.
    pub gusts: &'a [String],
    /// `--turbulence dryden:...` (replaces the config's `[turbulence]`).
    pub turbulence: Option<&'a str>,
    /// `--schedule FILE.csv` (replaces the config's `[schedule]`).
    pub schedule: Option<&'a Path>,
}

/// The disturbances of a simulation: the config's, with the command line's gusts added and its
/// turbulence in place of the config's. `None` when there are none.
fn gust_input(
    cfg: &crate::config::PlantSpec,
    plant: &crate::plant::DiscretePlant,
    opts: &SimOptions<'_>,
) -> Result<Option<crate::plant::GustInput>> {
    use crate::disturbance::{parse_gust_spec, parse_turbulence, Disturbances};
    if opts.turbulence.is_none() && opts.gusts.is_empty() {
        return Ok(cfg.gust_input(plant)?);
    }
    let (v, dt) = (plant.combined().airspeed_m_s, plant.dt_s());
    let turbulence = match opts.turbulence {
        Some(spec) => Some(parse_turbulence(spec, v, dt)?),
        None => match &cfg.disturbance.turbulence {
            Some(t) => Some(t.build(v, dt).map_err(|e| anyhow!("{}: [turbulence]: {e}", cfg.source))?),
            None => None,
        },
    };
    let mut d = Disturbances::new(v, turbulence)?;
    for g in &cfg.disturbance.gust {
        d.schedule_gust(g.to_gust().map_err(|e| anyhow!("{}: [[gust]]: {e}", cfg.source))?)?;
    }
    for spec in opts.gusts {
        d.schedule_gust(parse_gust_spec(spec)?)?;
    }
    let what = if opts.turbulence.is_some() { "--turbulence" } else { "--gust" };
    Ok(Some(crate::plant::GustInput::new(d, plant.gusts(), dt).map_err(|e| anyhow!("{what}: {e}"))?))
}

/// Reads the artifact, the plant config (or the built-in defaults at 1 kHz) with `--rate` and
/// `--allow-unstable` applied, and builds the plant; prints the open-loop instability warning.
/// `aeroplant simulate` and `aeroplant fmu` build their plants here, so both run the same one.
pub fn build_plant(
    model: &Path,
    opts: &SimOptions<'_>,
) -> Result<(ModelArtifact, crate::config::PlantSpec, crate::plant::DiscretePlant)> {
    let art = ModelArtifact::read(model)?;
    // The flags go through the same override path as `aeroplant run`'s: validated with the file.
    let overrides =
        crate::config::Overrides { rate_hz: opts.rate_hz, allow_unstable: opts.allow_unstable, ..Default::default() };
    let cfg = crate::config::load_or_builtin(opts.config, &overrides)?;
    let plant = cfg.build_plant(&art.model).map_err(|e| anyhow!("{}", e.naming(&model.display().to_string())))?;
    if let Some(w) = crate::plant::stability::warning_line(plant.unstable_modes()) {
        eprintln!("{w}");
    }
    Ok((art, cfg, plant))
}

/// A controller in the loop of [`simulate_built`]: `f(k, y, out)` writes the absolute command
/// for step k from the outputs at step k (see [`Inputs::Feedback`]). Owned by the run (a batch
/// of runs holds one per run).
pub type Feedback<'a> = Box<dyn FnMut(u64, &[f64], &mut [f64]) + 'a>;

/// What one run of [`simulate_built`] gives: the rows, and where a schedule left the flight
/// condition.
pub struct Simulated {
    pub sim: crate::runtime::simulate::SimOutput,
    /// With a schedule: model updates during the run and the condition at its end.
    pub flight: Option<(u64, crate::runtime::envelope::FlightStatusRt)>,
}

/// The commands of one run, owned: an input table, doublets about the trim now, a controller
/// in the loop (with the table's or doublets' increments over trim added), or the trim held.
pub enum RunCommands<'f> {
    Table(InputTable),
    Doublets(DoubletInputs),
    Feedback(Feedback<'f>),
    Hold,
}

impl CommandSource for RunCommands<'_> {
    fn command(&mut self, k: u64, y: &[f64], trim: &[f64], dt_s: f64, u: &mut [f64]) -> Result<(), SimError> {
        match self {
            RunCommands::Table(t) => Inputs::Table(t).command(k, y, trim, dt_s, u),
            // `u` starts as the plant's trim now (it moves with a schedule): doublets about it.
            RunCommands::Doublets(d) => Inputs::Fn(&|k, out: &mut [f64]| d.add(k, out)).command(k, y, trim, dt_s, u),
            RunCommands::Feedback(f) => Inputs::Feedback(&mut **f).command(k, y, trim, dt_s, u),
            RunCommands::Hold => Inputs::Rows(&[]).command(k, y, trim, dt_s, u),
        }
    }
}

/// One run of `simulate`, set up from its arguments before any step: its commands, its gusts
/// and turbulence, and its flight schedule. A single run steps it with
/// [`simulate_planned`]; a campaign's lockstep blocks step many through one batched plant.
pub struct RunPlan<'f> {
    pub commands: RunCommands<'f>,
    pub gust: Option<crate::plant::GustInput>,
    pub envelope: Option<crate::runtime::envelope::EnvelopeRt>,
}

/// Sets up one offline run on a plant built by [`build_plant`] (and not stepped since, e.g. a
/// clone of it): `opts`' gusts and turbulence, the commands of `input` or `doublets`, and
/// optionally a controller in the loop (whose command then has the input's or doublets'
/// increments over trim added). The errors are the ones `aeroplant simulate` reports.
#[allow(clippy::too_many_arguments)]
pub fn plan_run<'f>(
    model: &Path,
    art: &ModelArtifact,
    cfg: &crate::config::PlantSpec,
    plant: &crate::plant::DiscretePlant,
    opts: &SimOptions<'_>,
    input: Option<&Path>,
    doublets: &[String],
    feedback: Option<Feedback<'f>>,
) -> Result<RunPlan<'f>> {
    let gust = gust_input(cfg, plant, opts)?;
    // A schedule (flag or config) flies the model's family; lockstep-like, on this thread.
    let envelope = match &cfg.schedule {
        None => None,
        Some(s) => {
            if art.family.is_none() {
                bail!(
                    "--schedule: the model artifact {} has no model family (assemble it again with this version)",
                    model.display()
                );
            }
            if feedback.is_some() {
                bail!("a controller in the loop cannot fly a schedule (its trim is the model's)");
            }
            crate::runtime::envelope::for_family(art.family.as_ref(), &art.model, plant, Some(s), false)
                .map_err(|e| anyhow!("{}: {e}", model.display()))?
        }
    };
    if input.is_some() && !doublets.is_empty() {
        bail!("--input and --doublet are exclusive");
    }
    let table = match input {
        Some(p) => Some(InputTable::from_csv_path(p, plant)?),
        None => None,
    };
    let dins = match doublets.is_empty() {
        true => None,
        false => {
            let ds: Vec<Doublet> = doublets.iter().map(|s| parse_doublet(s)).collect::<Result<_>>()?;
            Some(DoubletInputs::new(plant, &ds)?)
        }
    };
    let (trim, dt_s) = (plant.trim_command().to_vec(), plant.dt_s());
    let commands = match (feedback, table, dins) {
        (Some(mut law), table, dins) => {
            let mut scratch = vec![0.0; trim.len()];
            RunCommands::Feedback(Box::new(move |k: u64, y: &[f64], out: &mut [f64]| {
                law(k, y, out);
                if let Some(t) = &table {
                    t.command(k, dt_s, &mut scratch);
                    for ((o, s), t0) in out.iter_mut().zip(&scratch).zip(&trim) {
                        *o += s - t0;
                    }
                }
                if let Some(d) = &dins {
                    d.add(k, out);
                }
            }))
        }
        (None, Some(t), _) => RunCommands::Table(t),
        (None, None, Some(d)) => RunCommands::Doublets(d),
        (None, None, None) if gust.is_some() || envelope.is_some() => RunCommands::Hold,
        (None, None, None) => bail!("one of --input CSV or --doublet SURFACE,AMPLITUDE,START,WIDTH is required"),
    };
    Ok(RunPlan { commands, gust, envelope })
}

/// Steps a [`RunPlan`] `n_steps` on the plant it was planned on, alone.
pub fn simulate_planned(
    plant: &mut crate::plant::DiscretePlant,
    mut plan: RunPlan<'_>,
    n_steps: u64,
) -> Result<Simulated> {
    let updates0 = plan.envelope.as_ref().map(|e| e.status().model_updates);
    let sim = crate::runtime::simulate::simulate_flying(
        plant,
        &mut plan.commands,
        n_steps,
        plan.gust.as_mut(),
        plan.envelope.as_mut(),
    )?;
    let flight = plan.envelope.map(|e| (e.status().model_updates - updates0.unwrap_or(0), e.status()));
    Ok(Simulated { sim, flight })
}

/// One offline run of `n_steps` on a plant built by [`build_plant`] (and not stepped since):
/// [`plan_run`] then [`simulate_planned`]. `aeroplant simulate` is this plus the recording;
/// `aeroplant campaign` runs the same plans (alone, or in lockstep blocks through one batched
/// plant whose every run is bit for bit the single plant's), so a campaign run is bit-identical
/// to the `simulate` invocation it stands for.
#[allow(clippy::too_many_arguments)]
pub fn simulate_built(
    model: &Path,
    art: &ModelArtifact,
    cfg: &crate::config::PlantSpec,
    plant: &mut crate::plant::DiscretePlant,
    opts: &SimOptions<'_>,
    input: Option<&Path>,
    doublets: &[String],
    n_steps: u64,
    feedback: Option<Feedback<'_>>,
) -> Result<Simulated> {
    let plan = plan_run(model, art, cfg, plant, opts, input, doublets, feedback)?;
    simulate_planned(plant, plan, n_steps)
}

/// Offline simulation to a CSV (`.csv`) or MCAP (`.mcap`) recording.
pub fn run_simulate(
    model: &Path,
    opts: &SimOptions<'_>,
    input: Option<&Path>,
    doublets: &[String],
    duration_s: f64,
    output: &Path,
) -> Result<String> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        bail!("--duration: must be a positive number of seconds, got {duration_s}");
    }
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("");
    let (csv, mcap) = match ext {
        "csv" => (Some(output), None),
        "mcap" => (None, Some(output)),
        _ => bail!("-o: {}: the recording must end in .csv or .mcap", output.display()),
    };
    // A schedule is checked, and the artifact asked for its model family, before any work.
    let schedule = match opts.schedule {
        Some(p) => {
            let s = crate::envelope::Schedule::from_csv(p).map_err(|e| anyhow!("--schedule: {e}"))?;
            if ModelArtifact::read(model)?.family.is_none() {
                bail!(
                    "--schedule: the model artifact {} has no model family (assemble it again with this version)",
                    model.display()
                );
            }
            Some(s)
        }
        None => None,
    };
    let (art, mut cfg, mut plant) = build_plant(model, opts)?;
    let n_steps = (duration_s * cfg.rate_hz).round() as u64;
    if schedule.is_some() {
        cfg.schedule = schedule;
    }
    let run = simulate_built(model, &art, &cfg, &mut plant, opts, input, doublets, n_steps, None)?;
    let layout = RecordLayout::from_plant(&plant, &cfg.plant_id);
    let sim = &run.sim;
    let rows = write_rows(csv, mcap, &layout, &sim.rows)?;
    let mut msg = format!("wrote {} ({rows} steps of {} s", output.display(), plant.dt_s());
    if sim.saturated_steps > 0 {
        msg.push_str(&format!(", {} steps with an actuator at a limit", sim.saturated_steps));
    }
    if let Some(k) = sim.diverged_at {
        msg.push_str(&format!(", DIVERGED at step {k}"));
    }
    if let Some((updates, st)) = &run.flight {
        msg.push_str(&format!(
            ", {updates} model updates, ending at V = {} m/s, rho = {:.5} kg/m3",
            st.v_m_s, st.rho_kg_m3
        ));
        if !st.held.is_empty() {
            msg.push_str(&format!(", held: {}", st.held.as_str()));
        }
    }
    msg.push_str(")\n");
    Ok(msg)
}

/// A CSV recording read back: column names (units stripped) and rows.
pub struct Recording {
    pub names: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

pub fn read_csv_recording(path: &Path) -> Result<Recording> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| anyhow!("{}: empty recording", path.display()))?;
    let names: Vec<String> = header.split(',').map(|h| h.split(" [").next().unwrap_or(h).trim().to_string()).collect();
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        let r: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| anyhow!("{}: line {}: not a row of numbers", path.display(), i + 2))?;
        if r.len() != names.len() {
            bail!("{}: line {}: {} values for {} columns", path.display(), i + 2, r.len(), names.len());
        }
        rows.push(r);
    }
    Ok(Recording { names, rows })
}

/// `aeroplant plot`: one panel per signal against sim time.
pub fn run_plot(recording: &Path, signals: &str, output: &Path) -> Result<String> {
    let rec = read_csv_recording(recording)?;
    let t = rec
        .names
        .iter()
        .position(|n| n == "sim_time_s")
        .ok_or_else(|| anyhow!("{}: no sim_time_s column", recording.display()))?;
    let mut panels = Vec::new();
    for s in signals.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let i = rec.names.iter().position(|n| n == s).ok_or_else(|| {
            anyhow!("--signals: no signal '{s}' in {} (have: {})", recording.display(), rec.names.join(", "))
        })?;
        let pts = rec.rows.iter().map(|r| (r[t], r[i])).collect();
        panels.push((s.to_string(), vec![Series { name: s.to_string(), points: pts }]));
    }
    if panels.is_empty() {
        bail!("--signals: give at least one signal name");
    }
    let title = recording.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    panels_png(output, &title, "sim time [s]", &panels).map_err(|e| anyhow!("{}: {e}", output.display()))?;
    Ok(format!("wrote {}\n", output.display()))
}
