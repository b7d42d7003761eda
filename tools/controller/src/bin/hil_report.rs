//! Writes the HIL doublet report (`tools/reports/hil_doublet/README.md` and its PNGs) from the
//! recordings of `tools/hil_doublet.sh`, plus the offline closed loop of the same law against
//! the same discrete plants (computed here).
//!
//! ```sh
//! cargo run -p aeroplant-controller --features design --bin hil_report -- --runs target/hil_doublet
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;

use aeroplant::artifact::ModelArtifact;
use aeroplant_controller::report::{peak_table, peak_table_md, plot, signals, PeakRow, Signal};
use aeroplant_controller::{design, offline, Gains, Trajectory};

#[derive(Parser)]
#[command(about = "Write the HIL doublet report (rigid against elastic; transports against the offline loop)")]
struct Args {
    /// Directory with fd.json, ae6.json and the recordings <model>_<transport>.csv.
    #[arg(long)]
    runs: Option<PathBuf>,
    /// Plant configuration of the runs.
    #[arg(long)]
    plant_config: Option<PathBuf>,
    /// Gains file (default: the bundled one).
    #[arg(long)]
    gains: Option<PathBuf>,
    /// Report directory.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn root() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    p.canonicalize().unwrap_or(p)
}

const MODELS: [(&str, &str, &[&str]); 2] = [
    ("fd", "rigid flight-dynamics model (quasi-steady)", &["--scenario", "flight-dynamics"]),
    (
        "ae6",
        "aeroelastic model, 6 elastic modes (RFA, Roger, 4 lags)",
        &["--scenario", "aeroelastic", "--elastic", "6"],
    ),
];
const TRANSPORTS: [&str; 2] = ["zenoh", "iceoryx2"];

struct ModelRun {
    key: &'static str,
    label: &'static str,
    artifact: ModelArtifact,
    offline: Trajectory,
    /// (transport, recording if present).
    hil: Vec<(&'static str, Option<Trajectory>)>,
}

fn model_file(runs: &Path, key: &str, args: &[&str]) -> Result<PathBuf> {
    let p = runs.join(format!("{key}.json"));
    if !p.is_file() {
        let case = root().join("config/cases/male-uav");
        let a = design::assemble(&case, args)?;
        std::fs::create_dir_all(runs)?;
        a.write(&p).map_err(|e| anyhow::anyhow!("{e}"))?;
        eprintln!("hil_report: assembled {}", p.display());
    }
    Ok(p)
}

fn agreement(m: &ModelRun) -> Vec<String> {
    m.hil
        .iter()
        .map(|(t, rec)| match rec {
            None => format!("| {} | {t} | not run | — | — |", m.key),
            Some(r) => match r.max_abs_diff(&m.offline) {
                Ok(d) => format!(
                    "| {} | {t} | {} | {} rows differ in any bit | max \\|Δ\\| = {d:.3e} |",
                    m.key,
                    r.len(),
                    r.bitwise_mismatches(&m.offline)
                ),
                Err(e) => format!("| {} | {t} | {} | not comparable: {e} | — |", m.key, r.len()),
            },
        })
        .collect()
}

type Classes<'a> = [Vec<&'a PeakRow>; 4];

/// (changed ≥ 10 %, slightly 1–10 %, unchanged < 1 %, not excited in either run).
fn classify(rows: &[PeakRow]) -> Classes<'_> {
    let mut big = Vec::new();
    let mut small = Vec::new();
    let mut none = Vec::new();
    let mut quiet = Vec::new();
    for r in rows {
        if r.not_excited() {
            quiet.push(r);
        } else if r.rel >= 0.10 {
            big.push(r);
        } else if r.rel >= 0.01 {
            small.push(r);
        } else {
            none.push(r);
        }
    }
    [big, small, none, quiet]
}

fn describe(r: &PeakRow) -> String {
    format!(
        "{} (peak {:.3} → {:.3} {}, largest difference {:.3} {} = {:.0} % at t = {:.2} s)",
        r.name,
        r.peak_rigid,
        r.peak_elastic,
        r.display_unit,
        r.peak_diff,
        r.display_unit,
        100.0 * r.rel,
        r.t_peak_diff
    )
}

fn run(a: Args) -> Result<()> {
    let runs = a.runs.unwrap_or_else(|| root().join("target/hil_doublet"));
    let pc = a.plant_config.unwrap_or_else(|| root().join("tools/controller/hil_plant.toml"));
    let out = a.out.unwrap_or_else(|| root().join("tools/reports/hil_doublet"));
    let gains = match &a.gains {
        Some(p) => Gains::load(p)?,
        None => Gains::bundled(),
    };
    std::fs::create_dir_all(&out)?;
    let sc = gains.scenario;

    let mut models = Vec::new();
    for (key, label, args) in MODELS {
        let path = model_file(&runs, key, args)?;
        let artifact = ModelArtifact::read(&path).map_err(|e| anyhow::anyhow!("{e}"))?;
        let (mut plant, cfg) = offline::build_plant(&path, &pc)?;
        let n = (sc.duration_s * cfg.rate_hz).round() as u64;
        // Through the config's gusts and turbulence when it has them, sampled as the daemon does.
        let mut gust = cfg.gust_input(&plant).map_err(|e| anyhow::anyhow!("{e}"))?;
        let run = offline::closed_loop_through(&mut plant, &gains, &sc.doublet, n, gust.as_mut())
            .with_context(|| key.to_string())?;
        eprintln!(
            "hil_report: {key} offline: {} steps, {} with an actuator limit active, {} clamped commands",
            n, run.saturated_steps, run.clamped_commands
        );
        let off = run.traj;
        off.write_csv(&runs.join(format!("{key}_offline.csv")))?;
        let hil = TRANSPORTS
            .iter()
            .map(|t| {
                let p = runs.join(format!("{key}_{t}.csv"));
                Ok((*t, if p.is_file() { Some(Trajectory::read_csv(&p)?) } else { None }))
            })
            .collect::<Result<Vec<_>>>()?;
        models.push(ModelRun { key, label, artifact, offline: off, hil });
    }
    let cfg = aeroplant::config::load_config(&pc).map_err(|e| anyhow::anyhow!("{e}"))?;

    // The time histories of the report: the zenoh recording when it exists and agrees, else
    // the offline loop (bit-identical when the recording exists).
    fn source(m: &ModelRun) -> (&Trajectory, &'static str) {
        match m.hil.iter().find_map(|(t, r)| r.as_ref().map(|r| (t, r))) {
            Some((t, r)) if r.max_abs_diff(&m.offline).is_ok_and(|d| d == 0.0) => {
                (r, if *t == "zenoh" { "the zenoh lockstep recording" } else { "the iceoryx2 lockstep recording" })
            }
            _ => (&m.offline, "the offline closed loop"),
        }
    }
    let (rigid_t, rigid_src) = source(&models[0]);
    let (elastic_t, elastic_src) = source(&models[1]);
    let k = gains.kinematics;
    let rigid = signals(rigid_t, k)?;
    let elastic = signals(elastic_t, k)?;
    let theta_ref = Signal {
        name: "theta_ref".into(),
        unit: "rad",
        scale: 180.0 / std::f64::consts::PI,
        display_unit: "deg",
        t: (0..rigid_t.len()).map(|i| rigid_t.time_s(i)).collect(),
        v: rigid_t.theta_ref.clone(),
    };
    let title = |w: &str| format!("HIL pitch doublet, male-uav: {w}, rigid vs 6 elastic modes");
    plot(&out.join("attitude.png"), &title("attitudes"), &["theta", "phi", "psi"], &rigid, &elastic, Some(&theta_ref))?;
    plot(&out.join("rates.png"), &title("body rates"), &["q", "p", "r"], &rigid, &elastic, None)?;
    let defl: Vec<String> = rigid_t.surfaces.iter().map(|s| format!("delta_{s}")).collect();
    let defl_refs: Vec<&str> = defl.iter().map(String::as_str).collect();
    plot(&out.join("surfaces.png"), &title("actual surface deflections"), &defl_refs, &rigid, &elastic, None)?;
    plot(&out.join("speeds.png"), &title("u, w, beta"), &["u", "w", "beta"], &rigid, &elastic, None)?;
    // Modal coordinates of the elastic run.
    let etas: Vec<String> =
        elastic_t.output_names.iter().filter(|n| n.starts_with("eta_") && !n.starts_with("eta_dot")).cloned().collect();
    if !etas.is_empty() {
        let t: Vec<f64> = (0..elastic_t.len()).map(|i| elastic_t.time_s(i)).collect();
        let panels: Vec<(String, Vec<aeroplant::plot::Series>)> = etas
            .iter()
            .map(|n| {
                let v = elastic_t.output(n).unwrap_or_default();
                (
                    format!("{n} [1]"),
                    vec![aeroplant::plot::Series { name: n.clone(), points: t.iter().copied().zip(v).collect() }],
                )
            })
            .collect();
        aeroplant::plot::panels_png(
            &out.join("elastic_modes.png"),
            "HIL pitch doublet, male-uav: elastic modal coordinates (aeroelastic run)",
            "t [s]",
            &panels,
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    }

    let rows = peak_table(&rigid, &elastic);
    let [big, small, none, quiet] = classify(&rows);

    // Closed-loop roots of the models the runs used (same gains, actuators of the plant config).
    let act = design::plant_actuators(&cfg, &models[0].artifact.model)?;
    let mut roots_md = String::new();
    for m in &models {
        let l = design::actuated_loop(m.label, &m.artifact.model, &act, &gains)?;
        let d = design::discrete_loop(m.label, &m.artifact.model, &act, &gains, cfg.dt_s())?;
        let _ = writeln!(
            roots_md,
            "* **{}** + actuators ({} states): max Re λ = {:.4} 1/s excluding the 4 kinematic roots \
             (x, z, y, ψ; \\|λ\\| ≤ {:.1e}); discrete loop at {} Hz: max \\|z\\| = {:.6}. Roots (complex below 60 rad/s, real below 25 rad/s):",
            m.label,
            l.n_states,
            l.max_re,
            l.kinematic_max(),
            cfg.rate_hz,
            d.max_abs_z
        );
        let lows: Vec<String> = design::summarize_roots(l.dynamic(), false)
            .iter()
            .map(|x| x.split_whitespace().collect::<Vec<_>>().join(" "))
            .collect();
        let _ = writeln!(roots_md, "  {}", lows.join("; "));
    }

    let mut md = String::new();
    let w = |md: &mut String, s: &str| {
        let _ = writeln!(md, "{s}");
    };
    w(&mut md, "# HIL scenario: symmetric pitch doublet, rigid vs aeroelastic (male-uav)");
    w(&mut md, "");
    w(&mut md, "GENERATED by `tools/hil_doublet.sh` (through `hil_report`); do not edit by hand.");
    w(&mut md, "");
    w(
        &mut md,
        "The closing demonstration of Baldelli, Chen & Panza (2006) on the bundled `male-uav` case: a preliminary",
    );
    w(&mut md, "flight controller designed on the quasi-steady rigid-body model flies the aeroelastic model with six");
    w(&mut md, "elastic modes through a symmetric doublet in the pitch command channel.");
    w(&mut md, "");
    w(&mut md, "## Setup");
    w(&mut md, "");
    for m in &models {
        let p = &m.artifact.provenance;
        let _ = writeln!(
            md,
            "* `{}.json`: {} — {} states ({} lag), modes {}, model hash `{}`.",
            m.key,
            m.label,
            m.artifact.model.n_states(),
            p.n_lag_states,
            p.modes.join(" "),
            m.artifact.model_hash()
        );
    }
    let pc_shown = pc.strip_prefix(root()).unwrap_or(&pc).display().to_string();
    let _ = writeln!(
        md,
        "* Plant: `{pc_shown}`: {} Hz lockstep, exact ZOH, third-order actuators (Butterworth, \
         −3 dB at 20 rad/s), ±20° / 60°/s limits, `allow_unstable` (the open-loop spiral root is +0.031 1/s).",
        cfg.rate_hz
    );
    let dist = &cfg.disturbance;
    if dist.turbulence.is_some() || !dist.gust.is_empty() {
        let _ = writeln!(
            md,
            "* Disturbances from the plant config: {}{} gust(s), seeded; the offline loop flies the same ones, \
             sampled as the daemon samples them.",
            if dist.turbulence.is_some() { "turbulence and " } else { "" },
            dist.gust.len()
        );
    }
    let d = &sc.doublet;
    let _ = writeln!(
        md,
        "* Reference: θ_ref = +{:.2}° for {} s from t = {} s, then −{:.2}° for {} s; φ_ref = 0. {} s simulated.",
        d.amplitude_rad.to_degrees(),
        d.width_s,
        d.start_s,
        d.amplitude_rad.to_degrees(),
        d.width_s,
        sc.duration_s
    );
    w(
        &mut md,
        "* Controller: `tools/controller/gains.toml` (generated by `design_gains`; method, weights and all design",
    );
    w(
        &mut md,
        "  roots in its comments): LQR per plane on the recovered stability-axis 4×4 models of the flight-dynamics",
    );
    w(
        &mut md,
        "  model, through the pseudo-inverse mixer of the four surfaces onto (q̇, ṗ, ṙ); pitch- and roll-attitude",
    );
    w(&mut md, "  hold with q, p, r inner loops and the (u, w), β full-state terms; Franklin–Powell reference input");
    w(&mut md, "  (longitudinally at frozen speed). The law, with x_lon = (u, w, q, θ), x_lat = (β, p, r, φ):");
    let g = &gains;
    let v = |x: &[f64]| x.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ");
    w(&mut md, "");
    w(&mut md, "  ```text");
    let _ = writeln!(
        md,
        "  q̇_cmd        = {} θ_ref − [{}] (x_lon − [{}] θ_ref)",
        v(&g.longitudinal.n_u),
        v(&g.longitudinal.k[0]),
        v(&g.longitudinal.n_x)
    );
    let _ = writeln!(md, "  ṗ_cmd        = −[{}] x_lat          (φ_ref = 0)", v(&g.lateral.k[0]));
    let _ = writeln!(md, "  ṙ_cmd        = −[{}] x_lat", v(&g.lateral.k[1]));
    for (i, s) in g.design.surfaces.iter().enumerate() {
        let _ = writeln!(md, "  {:<13}= [{}] (q̇_cmd, ṗ_cmd, ṙ_cmd)   [rad per rad/s²]", s, v(&g.mixer.matrix[i]));
    }
    w(&mut md, "  ```");
    w(&mut md, "");
    w(&mut md, "  The mixer columns are elevator-like (symmetric ruddervators plus a little symmetric aileron),");
    w(
        &mut md,
        "  aileron-like (antisymmetric ailerons) and rudder-like (antisymmetric ruddervators). On the design model",
    );
    w(
        &mut md,
        "  the mixer's residual cross-coupling between the planes is exactly zero (the case is mirror-symmetric), so",
    );
    w(&mut md, "  the longitudinal and lateral loops are coupled only through the plant itself.");
    w(&mut md, "");
    w(&mut md, "Closed-loop roots (the gains above, the plant's actuators):");
    w(&mut md, "");
    md.push_str(&roots_md);
    w(&mut md, "");
    w(&mut md, "## Transports against the offline closed loop");
    w(&mut md, "");
    w(
        &mut md,
        "Each run: `aeroplant run --mode lockstep` on the model, `aeroplant-controller` over the transport, state k →",
    );
    w(
        &mut md,
        "command k → state k+1. The offline loop (`aeroplant_controller::offline`) runs the same law against the same",
    );
    w(
        &mut md,
        "`DiscretePlant` built from the same artifact and plant configuration, with the runtime's command validation.",
    );
    w(&mut md, "");
    w(&mut md, "| model | transport | rows | bitwise comparison with offline | max abs difference |");
    w(&mut md, "|---|---|---:|---|---|");
    for m in &models {
        for l in agreement(m) {
            w(&mut md, &l);
        }
    }
    w(&mut md, "");
    w(
        &mut md,
        "Bit-identity is expected, not approximate: both transports carry the f64 values unchanged (little-endian",
    );
    w(
        &mut md,
        "bytes), the plant step is the same allocation-free arithmetic with a fixed summation order, and the control",
    );
    w(&mut md, "law is a pure function of the received values and the integer step index.");
    w(&mut md, "");
    w(&mut md, "## Rigid against elastic");
    w(&mut md, "");
    let _ = writeln!(
        md,
        "Time histories: rigid from {rigid_src}, elastic from {elastic_src}. ψ is integrated from the recorded"
    );
    w(
        &mut md,
        "rates with the model's ψ row (ψ̇ = r in stability axes at γ0 = 0), trapezoidal rule. The lateral panels",
    );
    w(&mut md, "(φ, ψ, p, r, β) show rounding-level noise only (see the table; mind their axis scales).");
    w(&mut md, "");
    w(&mut md, "![attitudes](attitude.png)");
    w(&mut md, "");
    w(&mut md, "![rates](rates.png)");
    w(&mut md, "");
    w(&mut md, "![surface deflections](surfaces.png)");
    w(&mut md, "");
    w(&mut md, "![u, w, beta](speeds.png)");
    w(&mut md, "");
    if !etas.is_empty() {
        w(&mut md, "![elastic modal coordinates](elastic_modes.png)");
        w(&mut md, "");
    }
    w(&mut md, "### Peak differences");
    w(&mut md, "");
    w(&mut md, "Relative difference = max_t \\|elastic − rigid\\| / max(peak rigid, peak elastic).");
    w(&mut md, "");
    md.push_str(&peak_table_md(&rows));
    w(&mut md, "");
    w(&mut md, "### Finding");
    w(&mut md, "");
    w(&mut md, "Classification by the relative difference above (≥ 10 %: changed; 1–10 %: slightly changed; < 1 %: unchanged).");
    w(&mut md, "");
    let list = |v: &[&PeakRow]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.iter().map(|r| describe(r)).collect::<Vec<_>>().join("; ")
        }
    };
    let _ = writeln!(md, "* **Changed by the elastic modes:** {}.", list(&big));
    let _ = writeln!(md, "* **Slightly changed:** {}.", list(&small));
    let _ = writeln!(
        md,
        "* **Unchanged (< 1 %):** {}.",
        if none.is_empty() {
            "none".into()
        } else {
            none.iter().map(|r| r.name.clone()).collect::<Vec<_>>().join(", ")
        }
    );
    let _ = writeln!(
        md,
        "* **Not excited in either run** (peaks below {:.0e} deg, deg/s or m/s, i.e. rounding level): {}.",
        aeroplant_controller::report::NOT_EXCITED,
        if quiet.is_empty() {
            "none".into()
        } else {
            quiet
                .iter()
                .map(|r| format!("{} (rigid {:.1e}, elastic {:.1e})", r.name, r.peak_rigid, r.peak_elastic))
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    if !etas.is_empty() {
        let peaks: Vec<String> = etas
            .iter()
            .map(|n| {
                let v = elastic_t.output(n).unwrap_or_default();
                format!("{n} {:.2e}", v.iter().fold(0.0f64, |m, x| m.max(x.abs())))
            })
            .collect();
        let _ =
            writeln!(md, "* Peak modal coordinates of the elastic run (modes E01–E06 in order): {}.", peaks.join(", "));
    }
    w(&mut md, "");
    w(&mut md, "The gains were designed once on the rigid model and not adjusted for this comparison.");
    w(&mut md, "");
    w(&mut md, "## Reproduce");
    w(&mut md, "");
    w(&mut md, "```sh");
    w(&mut md, "tools/hil_doublet.sh          # assemble, 4 lockstep runs (2 models x zenoh/iceoryx2), this report");
    w(&mut md, "```");
    w(&mut md, "");
    w(
        &mut md,
        "Recordings go to `target/hil_doublet/`: `<model>_<transport>.csv` (the controller's: step, t, θ_ref, every",
    );
    w(&mut md, "plant output, every command), `<model>_<transport>_plant.csv` (the daemon's own recording),");
    w(&mut md, "`<model>_offline.csv`, the daemon logs and the two model artifacts. The CI test");
    w(&mut md, "`tools/controller/tests/closed_loop.rs` repeats the four lockstep runs against in-process daemons and");
    w(
        &mut md,
        "asserts the bit-identity with the offline loop, the stability of every closed loop and bounded responses.",
    );
    std::fs::write(out.join("README.md"), md)?;
    println!("wrote {}", out.join("README.md").display());
    for m in &models {
        for l in agreement(m) {
            println!("{l}");
        }
    }
    print!("{}", peak_table_md(&rows));
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hil_report: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
