//! The `aeroplant` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

use aeroplant::cli::model_args::ModelArgs;
use aeroplant::cli::{analyze, export, fit, fmu, simulate, study};

#[derive(Parser)]
#[command(name = "aeroplant", version, about = "Unified aeroelastic / flight-dynamic plant toolkit")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Assemble a case into a model artifact (the file the plant daemon loads).
    Assemble {
        case_dir: PathBuf,
        #[command(flatten)]
        model: ModelArgs,
        /// Output artifact path (JSON).
        #[arg(short = 'o', long)]
        output: PathBuf,
    },
    /// The paper's Tables 2-3: rigid-body roots as elastic modes are added (quasi-steady and unsteady).
    Study {
        case_dir: Option<PathBuf>,
        /// `--elastic 0,1,6,13` gives the counts of elastic modes; fit options as for analyze.
        #[command(flatten)]
        model: ModelArgs,
        #[arg(long)]
        json: bool,
    },
    /// Fit the RFA and report its quality per element and per k (text/JSON), with Argand plots.
    Fit {
        case_dir: Option<PathBuf>,
        #[command(flatten)]
        model: ModelArgs,
        /// Entries to plot, `ROW:COL,...` by mode/surface name (default: the three worst).
        #[arg(long)]
        entries: Option<String>,
        /// Write an Argand PNG of the entries.
        #[arg(long)]
        plot: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Offline simulation of a model artifact with the plant's own step code.
    Simulate {
        model_file: PathBuf,
        /// Command table (CSV: `t` or `step` column, then one column per surface).
        #[arg(long)]
        input: Option<PathBuf>,
        /// SURFACE,AMPLITUDE_RAD,START_S,WIDTH_S (repeatable).
        #[arg(long)]
        doublet: Vec<String>,
        /// Simulated time [s].
        #[arg(long)]
        duration: f64,
        /// Plant config (actuators, limits, rate); default: built-in defaults at 1 kHz.
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long)]
        rate: Option<f64>,
        /// Also run a model the plant refuses: an unstable elastic root (flutter) or a root doubling
        /// faster than 0.5 s. Slow instabilities (e.g. a spiral mode) run without it, with a warning.
        #[arg(long)]
        allow_unstable: bool,
        /// Discrete gust, repeatable: `1-cos:axis=vertical|lateral,H=<m>,U=<m/s TAS>,t0=<s>`, or
        /// `U=cs25,alt=<m>[,Fg=<f>]` for the CS-25.341(a) design gust. Needs a model with gust inputs.
        #[arg(long)]
        gust: Vec<String>,
        /// Turbulence: `dryden:` or `vonkarman:` with `level=light|moderate|severe,alt=<m>` (MIL-F-8785C)
        /// or `sigma=<m/s>,L=<m>` (per axis: sigma_u, L_w, ...), `seed=<n>`, `axes=<uvw letters>`.
        #[arg(long)]
        turbulence: Option<String>,
        /// Flight-condition schedule (CSV: `t_s,V_m_s` and `altitude_m` or `rho_kg_m3`), flown as
        /// ramps between its rows; the model is rebuilt on the way (needs an artifact with a model
        /// family). Replaces the config's `[schedule]`.
        #[arg(long, value_name = "FILE.csv")]
        schedule: Option<PathBuf>,
        /// Recording: `.csv` or `.mcap`.
        #[arg(short = 'o', long)]
        output: PathBuf,
    },
    /// Monte-Carlo campaign: the runs of a spec (turbulence seeds, gusts, doublets, input files;
    /// open or closed loop) on every core, one results table; resumable, in shards.
    Campaign(aeroplant::cli::campaign::CampaignArgs),
    /// Join the results tables of a campaign's shards (same spec, every run exactly once).
    CampaignMerge(aeroplant::cli::campaign::MergeArgs),
    /// Export the plant as an FMI 2.0 Co-Simulation FMU (Linux x86-64) for Simulink, OpenModelica, Dymola, FMPy.
    Fmu {
        model_file: PathBuf,
        /// Plant config (actuators, limits, rate), as for simulate; default: built-in defaults at 1 kHz.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Plant step rate [Hz] (the FMU's dt_s = 1/rate); communication steps must be whole multiples.
        #[arg(long)]
        rate: Option<f64>,
        /// As for simulate.
        #[arg(long)]
        allow_unstable: bool,
        /// FMI version (only 2).
        #[arg(long, default_value_t = 2)]
        fmi: u32,
        /// The .fmu to write.
        #[arg(short = 'o', long)]
        output: PathBuf,
    },
    /// Plot time histories of a CSV recording.
    Plot {
        recording: PathBuf,
        /// Comma-separated signal names, e.g. q,theta,delta_aileron_L
        #[arg(long)]
        signals: String,
        #[arg(short = 'o', long)]
        output: PathBuf,
    },
    /// Export a model artifact for numpy / python-control.
    Export {
        model_file: PathBuf,
        /// npz | json
        #[arg(long, default_value = "npz")]
        format: String,
        #[arg(short = 'o', long)]
        output: PathBuf,
    },
    /// Assemble a case, name its roots, and compare with the classical closed form.
    Analyze {
        /// Case directory (manifest.toml, derivatives.toml, ...). Default: the bundled male-uav case.
        case_dir: Option<PathBuf>,
        #[command(flatten)]
        model: ModelArgs,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Flutter/divergence sweep (RFA state space or p-k), modes tracked by eigenvector correlation.
    Flutter(aeroplant::cli::flutter::FlutterArgs),
    /// Doublet-lattice method: the panel AIC Q_jj(k) (PANELS.json -o AIC.npz|AIC.op4) or a case's
    /// QHH/QHC/QHG tables from its dlm/ panel model (CASE_DIR --generalize).
    Dlm(aeroplant::cli::dlm::DlmArgs),
    /// Run the plant daemon: steps the model at a fixed rate (or in lockstep) and serves it over zenoh / iceoryx2.
    Run(aeroplant::daemon::RunArgs),
    /// Live view: a Foxglove WebSocket server following a running plant over zenoh (states,
    /// sensors, surfaces, command, flags, Status, Info; the recordings' channels).
    Foxglove(aeroplant::bridge::args::FoxgloveArgs),
    /// PX4 in the loop: the simulator end of PX4's simulator_mavlink interface (TCP 4560,
    /// MAVLink 2, lockstep), flying a running lockstep plant.
    Px4(aeroplant::autopilot::args::Px4Args),
    /// ArduPilot in the loop: the physics backend of ArduPilot's SITL JSON interface (UDP 9002,
    /// lockstep), flying a running lockstep plant.
    Ardupilot(aeroplant::autopilot::args::ArduPilotArgs),
}

fn bundled_case() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/cases/male-uav")
}

/// Write to stdout; a closed pipe (`| head`) is not an error.
fn emit(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Assemble { case_dir, model, output } => {
            let (a, notes) = export::assemble_artifact(&case_dir, &model)?;
            a.write(&output)?;
            for n in notes {
                emit(&format!("{n}\n"))?;
            }
            emit(&format!(
                "wrote {} ({} states, {} inputs, {} outputs, scenario {}, model hash {})\n",
                output.display(),
                a.model.n_states(),
                a.model.n_inputs(),
                a.model.n_outputs(),
                a.model.scenario,
                a.model_hash()
            ))?;
        }
        Command::Study { case_dir, model, json } => {
            let v = study::study_json(&case_dir.unwrap_or_else(bundled_case), &model)?;
            let text = if json { serde_json::to_string_pretty(&v)? + "\n" } else { study::study_text(&v)? };
            emit(&text)?;
        }
        Command::Fit { case_dir, model, entries, plot, json } => {
            let (prep, gate, rows, cols) = fit::fit_case(&case_dir.unwrap_or_else(bundled_case), &model)?;
            for w in &gate.warnings {
                eprintln!("aeroplant: warning: {w}");
            }
            if let Some(png) = plot {
                let e = match entries {
                    Some(spec) => fit::parse_entries(&spec, &rows, &cols)?,
                    None => fit::default_entries(&prep),
                };
                fit::argand_png(&png, &prep, &e, &rows, &cols)?;
            }
            let text = if json {
                let mut v = serde_json::to_value(&prep.report)?;
                v["fit_choices"] = serde_json::to_value(&prep.physics)?;
                v["gate"] = serde_json::to_value(&gate)?;
                serde_json::to_string_pretty(&v)? + "\n"
            } else {
                let choices = prep.physics.as_ref().map(|p| p.to_text()).unwrap_or_default();
                choices + &prep.report.to_text(&rows, &cols) + &gate.summary() + "\n"
            };
            emit(&text)?;
        }
        Command::Simulate {
            model_file,
            input,
            doublet,
            duration,
            config,
            rate,
            allow_unstable,
            gust,
            turbulence,
            schedule,
            output,
        } => {
            let opts = simulate::SimOptions {
                config: config.as_deref(),
                rate_hz: rate,
                allow_unstable,
                gusts: &gust,
                turbulence: turbulence.as_deref(),
                schedule: schedule.as_deref(),
            };
            emit(&simulate::run_simulate(&model_file, &opts, input.as_deref(), &doublet, duration, &output)?)?;
        }
        Command::Fmu { model_file, config, rate, allow_unstable, fmi, output } => {
            let opts = simulate::SimOptions {
                config: config.as_deref(),
                rate_hz: rate,
                allow_unstable,
                gusts: &[],
                turbulence: None,
                schedule: None,
            };
            let s = fmu::export_fmu(&model_file, &opts, fmi, &output)?;
            emit(&format!(
                "wrote {} ({} bytes, FMI 2.0 co-simulation, {} inputs, {} outputs, dt {} s, guid {})\n",
                output.display(),
                s.bytes,
                s.n_inputs,
                s.n_outputs,
                s.dt_s,
                s.guid
            ))?;
        }
        Command::Campaign(args) => emit(&aeroplant::cli::campaign::run_campaign(&args)?)?,
        Command::CampaignMerge(args) => emit(&aeroplant::cli::campaign::run_merge(&args)?)?,
        Command::Plot { recording, signals, output } => emit(&simulate::run_plot(&recording, &signals, &output)?)?,
        Command::Export { model_file, format, output } => {
            export::export(&model_file, &format, &output)?;
            emit(&format!("wrote {}\n", output.display()))?;
        }
        Command::Analyze { case_dir, model, json } => {
            let dir = case_dir.unwrap_or_else(bundled_case);
            let v = analyze::analyze_json(&dir, &model)?;
            let text = if json { serde_json::to_string_pretty(&v)? + "\n" } else { analyze::analyze_text(&v)? };
            emit(&text)?;
        }
        Command::Flutter(args) => emit(&aeroplant::cli::flutter::run(&args)?)?,
        Command::Dlm(args) => emit(&aeroplant::cli::dlm::run(&args)?)?,
        Command::Run(args) => aeroplant::daemon::run_cli(&args)?,
        Command::Foxglove(args) => aeroplant::bridge::args::run_cli(&args)?,
        Command::Px4(args) => aeroplant::autopilot::args::run_px4(&args)?,
        Command::Ardupilot(args) => aeroplant::autopilot::args::run_ardupilot(&args)?,
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::from(2)
        }
    }
}
