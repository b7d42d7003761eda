//! `aeroplant flutter CASE_DIR --speeds START:STOP:COUNT [--density RHO] [--fixed-mach
//! [--true-speed V]] [--method state-space|pk|pk-rfa] [--json] [--plot root_locus.png]
//! [--fit-k-max K] [--fit-low-k-weight K0] [--min-mac M]` plus the shared [`ModelArgs`]: a
//! flutter/divergence sweep by [`crate::analysis::flutter`], printed as a crossing table and a
//! compact sweep table (or one JSON object `{"method", "sweep_kind", "branches", "crossings",
//! "sweep", "warnings", "setup"}`), optionally with a root-locus PNG. A progress bar goes to
//! stderr, drawn only when stderr is a terminal (indicatif's `ProgressDrawTarget::stderr()`), so
//! piped and test output is unaffected.
//!
//! Sweep: `--speeds` gives `COUNT` evenly spaced true airspeeds from `START` to `STOP` at the
//! density `--density` (default: the case's ρ). With `--fixed-mach` the true airspeed stays at
//! `--true-speed` (default: the case's V), so the case-Mach tables stay valid, and the `--speeds`
//! values are equivalent airspeeds at `--density`: ρ = ρ_ref (EAS/V)², q = ½ ρ_ref EAS².
//! A malformed `--speeds` is a one-line error naming `--speeds` (exit status 2 from `main`).
//!
//! Methods: `state-space` (the RFA model of Eqs. 6/25, fitted once, assembled per point),
//! `pk` (NASTRAN PK on the tabulated Q, structural modes only, no RFA), and `pk-rfa` (p-k on the
//! fitted RFA: a diagnostic; where it agrees with `state-space` but not with `pk`, the difference
//! is the RFA fit error, not the method).
//!
//! Fit: the physics-chosen fit of [`crate::rfa::policy`] with V_min = the lowest true airspeed
//! of the sweep (every flag of [`ModelArgs`] overrides its part). The fit gate
//! ([`crate::analysis::gate`]: p-k on the fitted table against p-k on the fit, at the sweep's
//! speeds) runs with every RFA method and its figures go to `setup.gate` and the warnings.
//!
//! Scenario ([`crate::spec::Purpose::Flutter`]): flutter needs elastic modes or lag states, so
//! without `--scenario` the model is `aeroelastic` (rigid + elastic modes with lags);
//! `quasi-steady-aeroelastic` and `full-frequency` are honoured as given, and an explicit
//! `flight-dynamics` is refused with a one-line error (it has nothing to flutter). `--method pk` ignores the RFA options but uses the
//! same mode selection (`--elastic`, `--mach-set`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use serde_json::{json, Value};

use crate::analysis::flutter::{self, FlutterResult, PkModel, PkOptions, SweepKind, TrackOptions};
use crate::analysis::gate;
use crate::cli::model_args::{self, ModelArgs};
use crate::unified::aeroelastic;

#[derive(Debug, Clone, Args)]
pub struct FlutterArgs {
    /// Case directory (manifest.toml with [structure] and [aero]).
    pub case_dir: PathBuf,
    /// Sweep START:STOP:COUNT (true airspeeds; equivalent airspeeds with --fixed-mach), e.g.
    /// 30:450:57.
    #[arg(long)]
    pub speeds: String,
    /// Air density of a velocity sweep (reference density with --fixed-mach). Default: the
    /// case's.
    #[arg(long)]
    pub density: Option<f64>,
    /// Keep the true airspeed (and so the Mach of the tables) fixed and sweep the density.
    #[arg(long)]
    pub fixed_mach: bool,
    /// True airspeed of a --fixed-mach sweep. Default: the case's V.
    #[arg(long)]
    pub true_speed: Option<f64>,
    /// state-space (RFA, Eqs. 6/25) | pk (tabulated Q, NASTRAN PK) | pk-rfa (p-k on the fitted
    /// RFA: a diagnostic that separates fit error from method)
    #[arg(long, default_value = "state-space")]
    pub method: String,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Write a root-locus PNG (Re λ vs Im λ of the tracked branches).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Smallest eigenvector correlation (MAC) accepted when tracking a branch.
    #[arg(long, default_value_t = 0.2)]
    pub min_mac: f64,
    #[command(flatten)]
    pub model: ModelArgs,
}

/// Parse `START:STOP:COUNT` into COUNT evenly spaced values.
pub fn parse_speeds(s: &str) -> Result<Vec<f64>> {
    let usage = || {
        anyhow!("--speeds: expected START:STOP:COUNT with 0 < START < STOP and COUNT >= 2 (e.g. 30:450:57), got '{s}'")
    };
    let parts: Vec<&str> = s.split(':').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(usage());
    }
    let start: f64 = parts[0].parse().map_err(|_| usage())?;
    let stop: f64 = parts[1].parse().map_err(|_| usage())?;
    let count: usize = parts[2].parse().map_err(|_| usage())?;
    if !(start.is_finite() && stop.is_finite() && start > 0.0 && stop > start && count >= 2) {
        return Err(usage());
    }
    Ok((0..count).map(|i| start + (stop - start) * i as f64 / (count - 1) as f64).collect())
}

/// Run the sweep and return (result, JSON description of the setup).
pub fn run_sweep(args: &FlutterArgs) -> Result<(FlutterResult, Value)> {
    let speeds = parse_speeds(&args.speeds)?;
    let method = args.method.as_str();
    if !matches!(method, "state-space" | "pk" | "pk-rfa") {
        bail!("--method: unknown method '{method}' (expected state-space, pk or pk-rfa)");
    }
    if !(args.min_mac.is_finite() && (0.0..=1.0).contains(&args.min_mac)) {
        bail!("--min-mac: {} is not in [0, 1]", args.min_mac);
    }
    let loaded = model_args::load(&args.case_dir)?;
    let case = &loaded.case;
    let mats = loaded.matrices.as_ref().ok_or_else(|| {
        anyhow!(
            "case '{}': flutter needs [structure] and [aero] tables (a derivatives-only case has no elastic modes)",
            case.name
        )
    })?;
    // `--at` gives the reference point: the sweep's density (and the Mach of the tables).
    let at = match &args.model.at {
        None => None,
        Some(a) => Some(crate::envelope::PointSpec::parse(a).map_err(|e| anyhow!("--at: {e}"))?.resolve(&case.flight)?),
    };
    let rho = match (at, args.density) {
        (Some(_), Some(_)) => bail!("--at and --density: give the sweep's density once"),
        (Some(c), None) => c.rho_kg_m3,
        (None, d) => d.unwrap_or(case.flight.rho),
    };
    let kind = if args.fixed_mach {
        SweepKind::FixedMach { v: args.true_speed.unwrap_or(case.flight.v), rho_ref: rho }
    } else {
        if args.true_speed.is_some() {
            bail!("--true-speed: only meaningful with --fixed-mach");
        }
        SweepKind::Velocity { rho }
    };
    let points = flutter::sweep_points(&kind, &speeds).map_err(|e| anyhow!("--speeds/--density: {e}"))?;
    let mut opts = args.model.options();
    if opts.v_min.is_none() {
        opts.v_min = Some(points.iter().map(|p| p.v).fold(f64::INFINITY, f64::min));
    }
    if opts.v_max.is_none() {
        opts.v_max = Some(points.iter().map(|p| p.v).fold(0.0, f64::max));
    }
    let spec = opts.validate()?;
    let scenario = spec.scenario_for_purpose(case, crate::spec::Purpose::Flutter)?;
    let mach_set = spec.mach_index(mats)?;
    let track = TrackOptions { min_mac: args.min_mac, ..TrackOptions::default() };
    let pb = progress_bar(points.len());
    let mut tick = || pb.inc(1);
    let mut setup = json!({
        "case": case.name,
        "case_dir": args.case_dir.display().to_string(),
        "scenario": scenario.name(),
        "mach_set": mats.aero[mach_set].label,
        "mach": mats.aero[mach_set].mach,
        "semichord_b": case.reference.b_semichord,
        "sweep_kind": kind,
        "at": at,
    });
    let res = if method == "pk" {
        let idx = aeroelastic::select_modes(case, scenario, &args.model.elastic()?)?;
        setup["modes"] = json!(idx.iter().map(|&i| case.modes[i].name.clone()).collect::<Vec<_>>());
        setup["pk"] = json!({"table": "tabulated", "interpolation": "piecewise linear in k (Re and Im)", "tol": 1e-6, "max_iter": 50});
        // At `--at`'s Mach between two tables: p-k on the table interpolated in Mach.
        let model = match at.filter(|_| mats.aero.len() > 1) {
            Some(c) => {
                let mut sorted: Vec<&aeroelastic::MachTable> = mats.aero.iter().collect();
                sorted.sort_by(|a, b| a.mach.total_cmp(&b.mach));
                let (lo, hi) = (sorted[0], sorted[sorted.len() - 1]);
                if c.mach < lo.mach - 1e-9 || c.mach > hi.mach + 1e-9 {
                    bail!(
                        "--at: Mach {} is outside the tabulated Mach range {} to {} (no extrapolation)",
                        c.mach,
                        lo.mach,
                        hi.mach
                    );
                }
                let i = sorted.windows(2).position(|w| c.mach <= w[1].mach).unwrap_or(0);
                let (a, b) = (sorted[i], sorted[i + 1]);
                let table = crate::rfa::mach::interpolate_tables(&a.table, a.mach, &b.table, b.mach, c.mach)
                    .map_err(|e| anyhow!("--at: {e}"))?;
                setup["pk"]["table"] = json!(format!("{} and {} interpolated to Mach {}", a.label, b.label, c.mach));
                let mut m = mats.clone();
                m.aero[mach_set].table = table;
                PkModel::from_case(case, &m, &idx, mach_set)?
            }
            None => PkModel::from_case(case, mats, &idx, mach_set)?,
        };
        flutter::pk_sweep(&model, kind, &points, &PkOptions { track, ..PkOptions::default() }, &mut tick)?
    } else {
        // The gate compares velocity sweeps: for a fixed-Mach (density) sweep it runs at the
        // true speed and the sweep's densities are not gated.
        let (gate_speeds, gate_rho) = if args.fixed_mach {
            (vec![points[0].v], case.flight.rho)
        } else {
            (points.iter().map(|p| p.v).collect::<Vec<f64>>(), points[0].rho)
        };
        let (mut prep, g) =
            crate::spec::prepare_gated(&loaded, mats, &spec, scenario, spec.elastic.clone(), &gate_speeds, gate_rho)?;
        // At `--at`'s Mach: the family's aerodynamics there (interpolated between two tables).
        if let Some(c) = at {
            let family = crate::spec::family_of(&loaded, mats, &spec, &prep)?;
            let (aero, tables, warn) = family.aero_at(c.mach).map_err(|e| anyhow!("--at: {e}"))?;
            prep.aero_fit = aero;
            setup["mach_tables"] = json!(tables);
            if let Some(w) = warn {
                setup["mach_warning"] = json!(w);
            }
        }
        let gate = Some(g);
        setup["fit"] = json!({
            "method": prep.report.method,
            "lag_roots": prep.report.lag_roots,
            "n_lag_states": prep.report.n_lag_states,
            "k": prep.report.k,
            "k_error": prep.report.k_error,
            "max_error": prep.report.max_error,
            "rms_error": prep.report.rms_error,
            "choices": prep.physics,
            "warnings": prep.report.warnings,
        });
        setup["gate"] = json!(gate);
        setup["modes"] = json!(prep.mode_idx.iter().map(|&i| case.modes[i].name.clone()).collect::<Vec<_>>());
        let mut r = if method == "state-space" {
            flutter::state_space_sweep(case, &prep, kind, &points, &track, &mut tick)?
        } else {
            setup["pk"] = json!({"table": "fitted RFA at k = 0 and 200 log-spaced k", "interpolation": "piecewise linear in k (Re and Im)", "tol": 1e-6, "max_iter": 50});
            let model = PkModel::from_rfa(case, &prep)?;
            let mut r =
                flutter::pk_sweep(&model, kind, &points, &PkOptions { track, ..PkOptions::default() }, &mut tick)?;
            r.method = "pk-rfa".into();
            r
        };
        r.warnings.extend(prep.physics.iter().flat_map(|p| p.notes.clone()));
        r.warnings.extend(gate.iter().flat_map(|g| g.warnings.clone()));
        // The fit's error where each crossing sits: k = ωb/V, the table read linearly in k.
        let b = case.reference.b_semichord;
        setup["fit_error_at_crossings"] = json!(r
            .crossings
            .iter()
            .map(|c| {
                let k = 2.0 * std::f64::consts::PI * c.frequency_hz * b / c.speed;
                json!({"mode": c.mode, "k": k, "error": crate::rfa::k_error_interpolated(&prep.table, &prep.rfa, k)})
            })
            .collect::<Vec<_>>());
        r
    };
    pb.finish_and_clear();
    Ok((res, setup))
}

fn progress_bar(n: usize) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::with_draw_target(Some(n as u64), indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("flutter sweep {bar:40} {pos}/{len} points [{elapsed_precise}]")
    {
        pb.set_style(style);
    }
    pb
}

/// The whole command: text or JSON on the returned string; the PNG if asked.
pub fn run(args: &FlutterArgs) -> Result<String> {
    let (res, setup) = run_sweep(args)?;
    if let Some(path) = &args.plot {
        root_locus_png(
            path,
            &res,
            &format!("{} — {} root locus", setup["case"].as_str().unwrap_or("case"), res.method),
        )
        .map_err(|e| anyhow!("--plot {}: {e}", path.display()))?;
    }
    if args.json {
        let mut v = serde_json::to_value(&res).context("serialising the flutter result")?;
        v["setup"] = setup;
        Ok(serde_json::to_string_pretty(&v)? + "\n")
    } else {
        Ok(text(&res, &setup))
    }
}

fn fmt_opt(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.prec$}"),
        _ => "-".to_string(),
    }
}

/// Human-readable report: setup line, crossing table, compact sweep table.
pub fn text(res: &FlutterResult, setup: &Value) -> String {
    let mut s = String::new();
    let fixed = matches!(res.sweep_kind, SweepKind::FixedMach { .. });
    let (first, last) = (res.sweep.first(), res.sweep.last());
    let _ = write!(s, "flutter: case {}, method {}", setup["case"].as_str().unwrap_or("?"), res.method);
    if res.method != "pk" {
        let _ = write!(
            s,
            " ({}, {} fit, {} lag states, max fit error {:.3})",
            setup["scenario"].as_str().unwrap_or("?"),
            setup["fit"]["method"].as_str().unwrap_or("?"),
            setup["fit"]["n_lag_states"],
            setup["fit"]["max_error"].as_f64().unwrap_or(f64::NAN)
        );
    } else {
        let _ = write!(s, " (tabulated Q, linear in k)");
    }
    let _ = writeln!(s);
    if let Ok(p) = serde_json::from_value::<crate::rfa::policy::PhysicsFitReport>(setup["fit"]["choices"].clone()) {
        s += &p.to_text();
    }
    if let Ok(g) = serde_json::from_value::<gate::GateReport>(setup["gate"].clone()) {
        let _ = writeln!(s, "{}", g.summary());
    }
    if let (Some(a), Some(b)) = (first, last) {
        match res.sweep_kind {
            SweepKind::Velocity { rho } => {
                let _ = writeln!(
                    s,
                    "sweep: V = {} .. {} m/s ({} points) at rho = {rho}",
                    a.speed,
                    b.speed,
                    res.sweep.len()
                );
            }
            SweepKind::FixedMach { v, rho_ref } => {
                let _ = writeln!(
                    s,
                    "sweep: fixed Mach (V = {v} m/s), EAS = {} .. {} m/s at rho_ref = {rho_ref} (rho = {:.4} .. {:.4}, {} points)",
                    a.eas,
                    b.eas,
                    a.density,
                    b.density,
                    res.sweep.len()
                );
            }
        }
    }
    let _ = writeln!(s, "\ncrossings:");
    if res.crossings.is_empty() {
        let _ = writeln!(s, "  none in the sweep range");
    } else {
        let _ = writeln!(
            s,
            "  {:<11} {:<22} {:>10} {:>10} {:>10} {:>12} {:>9}",
            "kind", "mode", "V [m/s]", "EAS [m/s]", "rho", "q [Pa]", "f [Hz]"
        );
        for c in &res.crossings {
            let _ = writeln!(
                s,
                "  {:<11} {:<22} {:>10.2} {:>10.2} {:>10.4} {:>12.1} {:>9.3}",
                c.kind.name(),
                c.mode,
                c.speed,
                c.eas,
                c.density,
                c.dynamic_pressure,
                c.frequency_hz
            );
        }
        for e in setup["fit_error_at_crossings"].as_array().into_iter().flatten() {
            let err = e["error"].as_f64().map_or("- (outside the table)".to_string(), |x| format!("{x:.3e}"));
            let _ = writeln!(
                s,
                "  fit error at the crossing of {} (k = {:.4}): {err} (|Q_fit - Q_table|_F / |Q_table|_F, table linear in k)",
                e["mode"].as_str().unwrap_or("?"),
                e["k"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    // compact sweep table: at most ~30 rows
    let n = res.sweep.len();
    let step = n.div_ceil(30).max(1);
    let _ = writeln!(s, "\nsweep (per tracked branch: f [Hz] / zeta; '-' = not tracked at that point):");
    let xname = if fixed { "EAS" } else { "V" };
    let _ = write!(s, "  {xname:>8}");
    for b in &res.branches {
        let nm: String = b.mode.chars().rev().take(16).collect::<Vec<_>>().into_iter().rev().collect();
        let _ = write!(s, " | {nm:>16}");
    }
    let _ = writeln!(s);
    for (i, p) in res.sweep.iter().enumerate() {
        if i % step != 0 && i != n - 1 {
            continue;
        }
        let _ = write!(s, "  {:>8.2}", if fixed { p.eas } else { p.speed });
        for b in &res.branches {
            match p.branches.iter().find(|x| x.mode == b.mode) {
                Some(x) => {
                    let _ = write!(s, " | {:>7.3} {:>8}", x.freq_hz, fmt_opt(x.zeta, 4));
                }
                None => {
                    let _ = write!(s, " | {:>16}", "-");
                }
            }
        }
        let _ = writeln!(s);
    }
    if step > 1 {
        let _ = writeln!(s, "  (every {step}th point; --json lists all)");
    }
    let weak: Vec<String> = res
        .branches
        .iter()
        .filter(|b| b.min_mac < 0.5)
        .map(|b| format!("{} (min MAC {:.2})", b.mode, b.min_mac))
        .collect();
    if !weak.is_empty() {
        let _ = writeln!(s, "\nweakly tracked branches: {}", weak.join(", "));
    }
    if !res.warnings.is_empty() {
        let _ = writeln!(s, "\nwarnings:");
        for w in &res.warnings {
            let _ = writeln!(s, "  {w}");
        }
    }
    s
}

/// Root locus: Re λ vs Im λ [rad/s] of every tracked branch (a colour per branch, a circle at
/// the first sweep point), crossings marked with crosses on the imaginary axis.
pub fn root_locus_png(path: &Path, res: &FlutterResult, title: &str) -> Result<(), String> {
    use plotters::prelude::*;
    crate::plot::init_fonts();
    let series: Vec<(String, Vec<(f64, f64)>)> = res
        .branches
        .iter()
        .map(|b| {
            let pts = res
                .sweep
                .iter()
                .filter_map(|p| p.branches.iter().find(|x| x.mode == b.mode).map(|x| (x.re, x.im)))
                .collect();
            (b.mode.clone(), pts)
        })
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (0.0f64, 0.0f64, 0.0f64, 1.0f64);
    for (_, pts) in &series {
        for &(x, y) in pts {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    let px = ((x1 - x0) * 0.05).max(1e-6);
    let py = ((y1 - y0) * 0.05).max(1e-6);
    let root = BitMapBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("Re λ [1/s]")
        .y_desc("Im λ [rad/s]")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(LineSeries::new([(0.0, y0 - py), (0.0, y1 + py)], BLACK.stroke_width(1)))
        .map_err(|e| e.to_string())?;
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().take(1).map(|&p| Circle::new(p, 5, c.filled()))).map_err(|e| e.to_string())?;
    }
    chart
        .draw_series(
            res.crossings
                .iter()
                .map(|c| Cross::new((0.0, c.frequency_hz * 2.0 * std::f64::consts::PI), 8, RED.stroke_width(3))),
        )
        .map_err(|e| e.to_string())?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
