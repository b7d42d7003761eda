//! Offline simulation: the same command validation and the same [`DiscretePlant::step`] as the
//! runtime, without clocks or threads, returning the recorded rows. Plus input generators: a
//! doublet and a CSV table reader.
//!
//! Row convention (as in [`crate::runtime::record`]): row i has `step_index` i ≥ 1, outputs at
//! t_i = i·dt, and `cmd` = the command held over [t_{i−1}, t_i), i.e. the command for step
//! i − 1.

use std::borrow::BorrowMut;
use std::path::Path;

use super::command::{CommandProcessor, WatchdogSettings};
use super::engine::dt_ns;
use super::io::IncomingCommand;
use super::record::RecordRow;
use crate::plant::{DiscretePlant, GustInput, StepOutcome};

/// Offline input errors.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    #[error("command for step {step}: {reason}")]
    Input { step: u64, reason: String },
    #[error("input CSV line {line}: {message}")]
    Csv { line: usize, message: String },
    #[error("unknown surface '{name}' (surfaces: {known})")]
    UnknownSurface { name: String, known: String },
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

/// A controller in the loop, see [`Inputs::Feedback`].
pub type FeedbackFn<'a> = &'a mut dyn FnMut(u64, &[f64], &mut [f64]);

/// Where the commands come from: absolute deflections (rad) per surface, for step k.
pub enum Inputs<'a> {
    /// `f(k, out)` fills the command for step k (`out` starts as the trim command).
    Fn(&'a dyn Fn(u64, &mut [f64])),
    /// Row k is the command for step k; after the last row the last row is held; no rows → trim.
    Rows(&'a [Vec<f64>]),
    /// Zero-order hold of a time/step table.
    Table(&'a InputTable),
    /// A controller in the loop: `f(k, y, out)` fills the command for step k from the plant's
    /// outputs at step k (`y`: before any step, the plant's current outputs; then those after
    /// step k − 1), `out` starting as the trim command. The command is then validated and held
    /// as any other, so a law that asks for more than the runtime accepts is an error.
    Feedback(FeedbackFn<'a>),
}

/// Result of [`simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutput {
    pub rows: Vec<RecordRow>,
    /// Step at which the plant diverged (the run stops there).
    pub diverged_at: Option<u64>,
    /// Steps with an active actuator limit.
    pub saturated_steps: u64,
}

/// Runs `n_steps` steps from the plant's current state. Commands are validated exactly as the
/// runtime validates them (an invalid one is an error naming the step).
pub fn simulate<I: CommandSource>(plant: &mut DiscretePlant, inputs: I, n_steps: u64) -> Result<SimOutput, SimError> {
    simulate_through(plant, inputs, n_steps, None)
}

/// [`simulate`] flying through `gust` (turbulence and scheduled gusts, from t = 0: the plant's
/// gust angles start at its sample at t = 0), with the runtime's exact sequence of samples, so a
/// lockstep run with the same settings and seed is bit-identical.
pub fn simulate_through<I: CommandSource>(
    plant: &mut DiscretePlant,
    inputs: I,
    n_steps: u64,
    gust: Option<&mut GustInput>,
) -> Result<SimOutput, SimError> {
    simulate_flying(plant, inputs, n_steps, gust, None)
}

/// [`simulate_through`] with a moving flight condition: before each step the envelope moves
/// the condition and updates the model exactly as the runtime's lockstep and batch modes do
/// (the same [`super::envelope::EnvelopeRt::before_step`]), so a schedule gives the same rows.
/// The run's own pieces (commands, gust rates, rows) are a [`RunSteps`].
pub fn simulate_flying<I: CommandSource>(
    plant: &mut DiscretePlant,
    inputs: I,
    n_steps: u64,
    gust: Option<&mut GustInput>,
    mut envelope: Option<&mut super::envelope::EnvelopeRt>,
) -> Result<SimOutput, SimError> {
    let mut run = RunSteps::start(plant, inputs, n_steps, gust);
    let mut y = plant.outputs().to_vec();
    while !run.is_done() {
        // A moving flight condition first: the trim the inputs are relative to is the one now.
        if let Some(e) = envelope.as_deref_mut() {
            let dt_s = plant.dt_s();
            e.before_step(run.step_index() as f64 * dt_s, dt_s, plant, run.gust_mut(), &|| 0);
            for w in e.take_warnings() {
                eprintln!("aeroplant simulate: warning: {w}");
            }
            run.follow_trim(plant.trim_command());
        }
        let (u, rates) = run.next(plant.trim_command(), plant.dt_s())?;
        let outcome = plant.step_with_gust(u, rates, &mut y);
        run.record(outcome, &y);
    }
    Ok(run.finish())
}

/// Where a run's commands come from: fills `u` with the absolute command for step k, given the
/// outputs at step k (`y`) and the plant's trim now.
pub trait CommandSource {
    fn command(&mut self, k: u64, y: &[f64], trim: &[f64], dt_s: f64, u: &mut [f64]) -> Result<(), SimError>;
}

impl<T: CommandSource + ?Sized> CommandSource for &mut T {
    fn command(&mut self, k: u64, y: &[f64], trim: &[f64], dt_s: f64, u: &mut [f64]) -> Result<(), SimError> {
        (**self).command(k, y, trim, dt_s, u)
    }
}

impl CommandSource for Inputs<'_> {
    fn command(&mut self, k: u64, y: &[f64], trim: &[f64], dt_s: f64, u: &mut [f64]) -> Result<(), SimError> {
        let nc = u.len();
        match self {
            Inputs::Fn(f) => {
                u.copy_from_slice(trim);
                f(k, u);
            }
            Inputs::Rows(rows) => {
                if let Some(r) = rows.get(k as usize).or(rows.last()) {
                    if r.len() != nc {
                        return Err(SimError::Input {
                            step: k,
                            reason: format!("{} deflections for {nc} surfaces", r.len()),
                        });
                    }
                    u.copy_from_slice(r);
                } else {
                    u.copy_from_slice(trim);
                }
            }
            Inputs::Table(t) => t.command(k, dt_s, u),
            Inputs::Feedback(f) => {
                u.copy_from_slice(trim);
                f(k, y, u);
            }
        }
        Ok(())
    }
}

/// One run's steps outside the plant: the command for step k from its inputs, validated and
/// held as the runtime validates and holds it; the gust rates over the step (the run's own
/// turbulence and gusts); and the recorded rows. [`simulate_flying`] drives one with a single
/// plant; a batch of runs (`aeroplant campaign`) drives one per run with a
/// [`crate::plant::batch::BatchPlant`], so both give the same rows. `G` is the gust input, owned
/// or borrowed.
pub struct RunSteps<I, G> {
    inputs: I,
    gust: Option<G>,
    proc: CommandProcessor,
    u: Vec<f64>,
    /// The outputs at step k (what a controller in the loop reads).
    y: Vec<f64>,
    out: SimOutput,
    k: u64,
    n_steps: u64,
    dt_ns: u64,
    done: bool,
}

impl<I: CommandSource, G: BorrowMut<GustInput>> RunSteps<I, G> {
    /// Starts a run of `n_steps` from `plant`'s current state: with a gust, the plant's gust
    /// angles are set to its sample at t = 0 (the run's initial condition).
    pub fn start(plant: &mut DiscretePlant, inputs: I, n_steps: u64, gust: Option<G>) -> Self {
        if let Some(g) = gust.as_ref() {
            plant.set_gust_angles(g.borrow().initial_angles());
        }
        let limits: Vec<_> = plant.actuators().iter().map(|a| a.limits).collect();
        let watchdog = WatchdogSettings { timeout_ns: u64::MAX, ..Default::default() };
        Self {
            inputs,
            gust,
            proc: CommandProcessor::new(plant.trim_command(), &limits, watchdog, 0),
            u: plant.trim_command().to_vec(),
            y: plant.outputs().to_vec(),
            out: SimOutput { rows: Vec::with_capacity(n_steps as usize), diverged_at: None, saturated_steps: 0 },
            k: 0,
            n_steps,
            dt_ns: dt_ns(plant.dt_s()),
            done: n_steps == 0,
        }
    }

    /// Whether the run has taken its last step (or diverged).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The step to take next.
    pub fn step_index(&self) -> u64 {
        self.k
    }

    /// The run's gust input.
    pub fn gust_mut(&mut self) -> Option<&mut GustInput> {
        self.gust.as_mut().map(|g| g.borrow_mut())
    }

    /// The trim the held command is about moved (a moving flight condition).
    pub fn follow_trim(&mut self, trim: &[f64]) {
        self.proc.follow_trim(trim);
    }

    /// The held command for step k (validated, as the runtime validates it: an invalid one is
    /// an error naming the step) and the gust rates over it (empty without a gust); `trim` and
    /// `dt_s` are the plant's now.
    pub fn next(&mut self, trim: &[f64], dt_s: f64) -> Result<(&[f64], &[f64]), SimError> {
        let k = self.k;
        self.inputs.command(k, &self.y, trim, dt_s, &mut self.u)?;
        let cmd = IncomingCommand::new(k, k + 1, 0, &self.u);
        self.proc
            .offer(&cmd, k * self.dt_ns)
            .map_err(|r| SimError::Input { step: k, reason: r.describe().to_string() })?;
        let rates: &[f64] = match self.gust.as_mut() {
            None => &[],
            Some(g) => g.borrow_mut().rates((k + 1) as f64 * dt_s),
        };
        Ok((self.proc.held(), rates))
    }

    /// Records step k: its outcome and the outputs y_k+1. A diverged run ends there (no row).
    pub fn record(&mut self, outcome: StepOutcome, y: &[f64]) {
        match outcome {
            StepOutcome::Ok => {}
            StepOutcome::Saturated => self.out.saturated_steps += 1,
            StepOutcome::Diverged => {
                self.out.diverged_at = Some(self.k);
                self.done = true;
                return;
            }
            StepOutcome::InvalidInput => unreachable!("validated by next"),
        }
        self.y.copy_from_slice(y);
        self.out.rows.push(RecordRow {
            step_index: self.k + 1,
            sim_time_ns: (self.k + 1) * self.dt_ns,
            cmd: self.proc.held().to_vec(),
            y: y.to_vec(),
        });
        self.k += 1;
        self.done = self.k >= self.n_steps;
    }

    /// The recorded run.
    pub fn finish(self) -> SimOutput {
        self.out
    }
}

/// A doublet on one surface: +A for `width_s`, then −A for `width_s`, added to trim.
#[derive(Debug, Clone, PartialEq)]
pub struct Doublet {
    pub surface: String,
    pub amplitude_rad: f64,
    pub start_s: f64,
    pub width_s: f64,
}

impl Doublet {
    /// Deflection increment at time t (the shape of the example controller's pitch doublet,
    /// [`aeroplant_law::Doublet`], on a surface).
    pub fn value_at(&self, t: f64) -> f64 {
        aeroplant_law::Doublet { amplitude_rad: self.amplitude_rad, start_s: self.start_s, width_s: self.width_s }
            .value_at(t)
    }
}

/// Doublets resolved against a plant's surfaces; the command at step k is trim + Σ doublets at
/// t_k = k·dt (the start of the hold interval).
#[derive(Debug, Clone)]
pub struct DoubletInputs {
    items: Vec<(usize, Doublet)>,
    trim: Vec<f64>,
    dt_s: f64,
}

impl DoubletInputs {
    pub fn new(plant: &DiscretePlant, doublets: &[Doublet]) -> Result<Self, SimError> {
        let surfaces = plant.surfaces();
        let mut items = Vec::new();
        for d in doublets {
            let i = surfaces
                .iter()
                .position(|s| *s == d.surface)
                .ok_or_else(|| SimError::UnknownSurface { name: d.surface.clone(), known: surfaces.join(", ") })?;
            items.push((i, d.clone()));
        }
        Ok(Self { items, trim: plant.trim_command().to_vec(), dt_s: plant.dt_s() })
    }

    /// Fills the command for step k: the plant's trim when this was made, plus the doublets.
    pub fn command(&self, k: u64, out: &mut [f64]) {
        out.copy_from_slice(&self.trim);
        self.add(k, out);
    }

    /// Adds the doublets at step k to `out` (which holds the trim the doublets are about, e.g.
    /// the trim of a flight condition that moves).
    pub fn add(&self, k: u64, out: &mut [f64]) {
        let t = k as f64 * self.dt_s;
        for (i, d) in &self.items {
            out[*i] += d.value_at(t);
        }
    }
}

/// Key column of an input table.
#[derive(Debug, Clone, PartialEq)]
pub enum InputKey {
    /// Seconds (column `t`, `time`, `time_s`, `t_s` or `sim_time_s`).
    Time(Vec<f64>),
    /// Step indices (column `step` or `step_index`).
    Step(Vec<u64>),
}

/// A command table read from CSV: a key column, then one column per surface (named `<surface>`
/// or `cmd:<surface>`, an optional ` [unit]` suffix is ignored). Surfaces without a column stay
/// at trim. Zero-order hold: step k uses the last row with key ≤ k (or ≤ k·dt); before the
/// first row, trim.
#[derive(Debug, Clone, PartialEq)]
pub struct InputTable {
    pub key: InputKey,
    /// Absolute commands, one full vector per row.
    pub rows: Vec<Vec<f64>>,
    trim: Vec<f64>,
}

fn strip_unit(h: &str) -> &str {
    let h = h.trim();
    match h.find(" [") {
        Some(i) if h.ends_with(']') => &h[..i],
        _ => h,
    }
}

impl InputTable {
    /// Parses CSV text for the given surfaces / trim.
    pub fn from_csv_str(text: &str, surfaces: &[String], trim: &[f64]) -> Result<Self, SimError> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| {
            let t = l.trim();
            !t.is_empty() && !t.starts_with('#')
        });
        let (hl, header) = lines.next().ok_or(SimError::Csv { line: 1, message: "empty file".into() })?;
        let cols: Vec<&str> = header.split(',').map(strip_unit).collect();
        let by_time = match cols[0] {
            "t" | "time" | "time_s" | "t_s" | "sim_time_s" => true,
            "step" | "step_index" => false,
            other => {
                return Err(SimError::Csv {
                    line: hl + 1,
                    message: format!(
                        "first column must be t|time|time_s|t_s|sim_time_s or step|step_index, got '{other}'"
                    ),
                })
            }
        };
        let mut map = Vec::new();
        for c in &cols[1..] {
            let name = c.strip_prefix("cmd:").unwrap_or(c);
            let i = surfaces
                .iter()
                .position(|s| s == name)
                .ok_or_else(|| SimError::UnknownSurface { name: name.to_string(), known: surfaces.join(", ") })?;
            map.push(i);
        }
        let mut times = Vec::new();
        let mut steps = Vec::new();
        let mut rows = Vec::new();
        for (ln, line) in lines {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != cols.len() {
                return Err(SimError::Csv {
                    line: ln + 1,
                    message: format!("{} fields, header has {}", f.len(), cols.len()),
                });
            }
            let num = |s: &str| -> Result<f64, SimError> {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| SimError::Csv { line: ln + 1, message: format!("not a finite number: '{s}'") })
            };
            if by_time {
                let t = num(f[0])?;
                if times.last().is_some_and(|&l| t < l) {
                    return Err(SimError::Csv { line: ln + 1, message: "time decreases".into() });
                }
                times.push(t);
            } else {
                let s: u64 = f[0]
                    .parse()
                    .map_err(|_| SimError::Csv { line: ln + 1, message: format!("not a step index: '{}'", f[0]) })?;
                if steps.last().is_some_and(|&l| s < l) {
                    return Err(SimError::Csv { line: ln + 1, message: "step decreases".into() });
                }
                steps.push(s);
            }
            let mut r = trim.to_vec();
            for (j, &i) in map.iter().enumerate() {
                r[i] = num(f[j + 1])?;
            }
            rows.push(r);
        }
        let key = if by_time { InputKey::Time(times) } else { InputKey::Step(steps) };
        Ok(Self { key, rows, trim: trim.to_vec() })
    }

    /// Reads a CSV file for `plant`'s surfaces.
    pub fn from_csv_path(path: &Path, plant: &DiscretePlant) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SimError::Io { path: path.display().to_string(), message: e.to_string() })?;
        Self::from_csv_str(&text, plant.surfaces(), plant.trim_command())
    }

    /// Fills the command for step k (step length `dt_s`).
    pub fn command(&self, k: u64, dt_s: f64, out: &mut [f64]) {
        let idx = match &self.key {
            InputKey::Step(s) => s.partition_point(|&x| x <= k),
            InputKey::Time(t) => {
                let tk = k as f64 * dt_s;
                // Tolerate rounding of k·dt against the table's decimal times.
                t.partition_point(|&x| x <= tk + 1e-9 * dt_s.max(1e-300))
            }
        };
        if idx == 0 {
            out.copy_from_slice(&self.trim);
        } else {
            out.copy_from_slice(&self.rows[idx - 1]);
        }
    }
}
