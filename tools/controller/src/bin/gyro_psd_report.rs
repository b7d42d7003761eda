//! `gyro_psd_report`: the gyro PX4 receives, elastic model against rigid model, in turbulence.
//! Reads two logs of `tools/python/mock_px4.py --log` (one row per HIL_SENSOR), estimates the
//! PSD of each gyro axis by Welch's method ([`aeroplant_controller::report::Welch`]) and writes
//! `OUT/README.md` (setup, table at the first wing-bending mode E01, conclusion) and
//! `OUT/gyro_psd.png` (log–log PSD of the axis where E01 shows most, and of the other two).
//! `tools/reports/gyro_psd/run.sh` makes the logs and runs this.
//!
//! ```sh
//! cargo run --release -p aeroplant-controller --features design --bin gyro_psd_report -- \
//!     --elastic elastic.csv --rigid rigid.csv --e01-re -7.5 --e01-im 16.2 --out tools/reports/gyro_psd
//! ```

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{anyhow, bail, Context, Result};
use clap::Parser;

use aeroplant::plot::{panels_png, Series};
use aeroplant_controller::report::Welch;

#[derive(Parser)]
#[command(about = "Write the gyro PSD report (elastic against rigid, at the first wing-bending mode)")]
struct Args {
    /// mock_px4.py log of the run with the aeroelastic model.
    #[arg(long)]
    elastic: PathBuf,
    /// mock_px4.py log of the run with the rigid model.
    #[arg(long)]
    rigid: PathBuf,
    /// Real part of the aeroelastic root elastic:E01, 1/s.
    #[arg(long, allow_hyphen_values = true)]
    e01_re: f64,
    /// Imaginary part of the aeroelastic root elastic:E01, rad/s.
    #[arg(long)]
    e01_im: f64,
    /// In-vacuo frequency of E01, Hz (for the text only).
    #[arg(long)]
    e01_in_vacuo_hz: Option<f64>,
    /// mock_px4.py log of a run with E01 as the only elastic mode (optional third curve).
    #[arg(long)]
    e01_only: Option<PathBuf>,
    /// The aeroelastic root elastic:E01 of that one-mode model, "RE,IM".
    #[arg(long, allow_hyphen_values = true)]
    e01_only_root: Option<String>,
    /// Every elastic root of the 6-mode model, "NAME:RE:IM" comma-separated (to name the peaks).
    #[arg(long, allow_hyphen_values = true, default_value = "")]
    roots: String,
    /// Report directory.
    #[arg(long, default_value = "tools/reports/gyro_psd")]
    out: PathBuf,
    /// Text file with the commands of the run (included verbatim).
    #[arg(long)]
    commands: Option<PathBuf>,
    /// The bridge's ready line of the elastic run (says where the gyro comes from).
    #[arg(long, default_value = "")]
    elastic_ready: String,
    /// The bridge's ready line of the rigid run.
    #[arg(long, default_value = "")]
    rigid_ready: String,
    /// The turbulence the daemon reported (one line, for the text).
    #[arg(long, default_value = "")]
    turbulence: String,
    /// Per-sample standard deviation of the bridge's gyro white noise, rad/s (the bridge's default).
    #[arg(long, default_value_t = 5.5e-4)]
    gyro_white_std: f64,
    /// Start of the analysed window, s (the turbulence filters start from rest).
    #[arg(long, default_value_t = 10.0)]
    skip_s: f64,
    /// Welch segment length, samples.
    #[arg(long, default_value_t = 2048)]
    seg: usize,
}

const AXES: [(&str, &str, &str); 3] =
    [("xgyro", "p", "roll rate"), ("ygyro", "q", "pitch rate"), ("zgyro", "r", "yaw rate")];

/// Frequencies (Hz) of the plot: log-spaced from `lo` to `hi`.
fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64)).collect()
}

/// One gyro log: sample interval (s) and the three axes (rad/s), mean removed, from `skip_s` on.
struct Log {
    dt: f64,
    t0: f64,
    axes: [Vec<f64>; 3],
}

fn read_log(path: &Path, skip_s: f64) -> Result<Log> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or_else(|| anyhow!("{}: empty", path.display()))?.split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).ok_or_else(|| anyhow!("{}: no column {n}", path.display()));
    let (ct, cx) = (col("time_usec")?, [col(AXES[0].0)?, col(AXES[1].0)?, col(AXES[2].0)?]);
    let (mut t, mut axes) = (Vec::new(), [Vec::new(), Vec::new(), Vec::new()]);
    for (i, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        let num = |c: usize| -> Result<f64> {
            f.get(c)
                .and_then(|s| s.parse::<f64>().ok())
                .ok_or_else(|| anyhow!("{}: row {}: bad column {c}", path.display(), i + 2))
        };
        let ts = num(ct)? * 1e-6;
        if ts < skip_s {
            continue;
        }
        t.push(ts);
        for (a, &c) in axes.iter_mut().zip(&cx) {
            a.push(num(c)?);
        }
    }
    if t.len() < 2 {
        bail!("{}: fewer than 2 samples after {skip_s} s", path.display());
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    for w in t.windows(2) {
        if ((w[1] - w[0]) - dt).abs() > 1e-9 {
            bail!("{}: uneven sampling at t = {} s", path.display(), w[0]);
        }
    }
    for a in &mut axes {
        let m = a.iter().sum::<f64>() / a.len() as f64;
        a.iter_mut().for_each(|v| *v -= m);
    }
    Ok(Log { dt, t0: t[0], axes })
}

/// Mean Welch PSD (per Hz) over 9 log-spaced frequencies in [lo, hi].
fn band(w: &Welch, x: &[f64], lo: f64, hi: f64) -> f64 {
    let g = log_grid(lo, hi, 9);
    g.iter().map(|&f| w.at_hz(x, f)).sum::<f64>() / g.len() as f64
}

/// PSD at E01 (the band f/1.1…1.1 f), its neighbours (0.4–0.6 f and 1/0.6–1/0.4 f, log-symmetric
/// about f) and the ratio of the first to the geometric mean of the neighbours (1 for a
/// spectrum that is locally a power law, whatever its slope).
#[derive(Debug, Clone, Copy)]
struct AtMode {
    s: f64,
    lo: f64,
    hi: f64,
}

impl AtMode {
    fn new(w: &Welch, x: &[f64], f: f64) -> Self {
        Self { s: band(w, x, f / 1.1, f * 1.1), lo: band(w, x, 0.4 * f, 0.6 * f), hi: band(w, x, f / 0.6, f / 0.4) }
    }
    fn ratio(&self) -> f64 {
        self.s / (self.lo * self.hi).sqrt()
    }
}

fn e(x: f64) -> String {
    format!("{x:.3e}")
}

fn run(a: Args) -> Result<()> {
    std::fs::create_dir_all(&a.out)?;
    let el = read_log(&a.elastic, a.skip_s)?;
    let ri = read_log(&a.rigid, a.skip_s)?;
    if (el.dt - ri.dt).abs() > 1e-12 {
        bail!("the two logs have different sample intervals ({} s, {} s)", el.dt, ri.dt);
    }
    let dt = el.dt;
    let w = Welch::new(dt, a.seg);
    let n = el.axes[0].len().min(ri.axes[0].len());
    let fs = 1.0 / dt;
    let f_nyq = 0.5 * fs;
    let wn = a.e01_re.hypot(a.e01_im);
    let zeta = -a.e01_re / wn;
    let f_d = a.e01_im / (2.0 * PI);
    let f_n = wn / (2.0 * PI);
    // The one-sided PSD of white noise of per-sample σ at the sample rate.
    let floor = 2.0 * a.gyro_white_std * a.gyro_white_std * dt;
    let f_hi = (0.5 * f_nyq, 0.96 * f_nyq);

    struct Row {
        name: &'static str,
        label: &'static str,
        el: AtMode,
        ri: AtMode,
        el_high: f64,
        ri_high: f64,
    }
    let rows: Vec<Row> = (0..3)
        .map(|k| {
            let (x, y) = (&el.axes[k][..n], &ri.axes[k][..n]);
            Row {
                name: AXES[k].1,
                label: AXES[k].2,
                el: AtMode::new(&w, x, f_d),
                ri: AtMode::new(&w, y, f_d),
                el_high: band(&w, x, f_hi.0, f_hi.1),
                ri_high: band(&w, y, f_hi.0, f_hi.1),
            }
        })
        .collect();
    // The axis where E01 shows most: the largest peak ratio of the elastic run.
    let best = (0..3).max_by(|&i, &j| rows[i].el.ratio().total_cmp(&rows[j].el.ratio())).unwrap_or(1);
    let b = &rows[best];

    // --- plot ---
    let grid = log_grid(0.2, 0.98 * f_nyq, 400);
    let mut order = vec![best];
    order.extend((0..3).filter(|&k| k != best));
    let mut panels = Vec::new();
    for &k in &order {
        let (x, y) = (&el.axes[k][..n], &ri.axes[k][..n]);
        let pe: Vec<(f64, f64)> = grid.iter().map(|&f| (f.log10(), w.at_hz(x, f).log10())).collect();
        let pr: Vec<(f64, f64)> = grid.iter().map(|&f| (f.log10(), w.at_hz(y, f).log10())).collect();
        let (ymin, ymax) =
            pe.iter().chain(&pr).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, v)| (a.min(v), b.max(v)));
        let lf = f_d.log10();
        let (x0, x1) = (grid[0].log10(), grid[grid.len() - 1].log10());
        panels.push((
            format!("{} ({}): log10 PSD [(rad/s)²/Hz]", AXES[k].1, AXES[k].0),
            vec![
                Series { name: "aeroelastic, 6 elastic modes (imu sensor)".into(), points: pe },
                Series { name: "rigid flight dynamics".into(), points: pr },
                Series { name: format!("E01 {f_d:.3} Hz"), points: vec![(lf, ymin), (lf, ymax)] },
                Series {
                    name: "gyro white-noise level".into(),
                    points: vec![(x0, floor.log10()), (x1, floor.log10())],
                },
            ],
        ));
    }
    panels_png(
        &a.out.join("gyro_psd.png"),
        "gyro sent to PX4 (HIL_SENSOR) in moderate Dryden turbulence: Welch PSD, elastic vs rigid",
        "log10 f [Hz]",
        &panels,
    )
    .map_err(|e| anyhow!(e))?;

    // --- README ---
    let mut md = String::new();
    writeln!(md, "# The gyro PX4 receives shows the first wing-bending mode")?;
    writeln!(md)?;
    writeln!(
        md,
        "GENERATED by `tools/reports/gyro_psd/run.sh` (the logs, then `gyro_psd_report`, \
         `tools/controller/src/bin/gyro_psd_report.rs`); do not edit by hand."
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "A lockstep plant flies through seeded moderate Dryden turbulence under `aeroplant px4` and \
         `tools/python/mock_px4.py` (its PD attitude hold, pitch held at the trim 2°); the mock logs every \
         HIL_SENSOR. The gyro of those messages is analysed twice: the plant running the bundled aeroelastic \
         model, and running the rigid flight-dynamics model of the same case."
    )?;
    writeln!(md)?;
    writeln!(md, "## What was run")?;
    writeln!(md)?;
    writeln!(md, "`tools/reports/gyro_psd/run.sh` (from the repository root; `$WORK` is its scratch directory, `$PREFIX_*`, `$PORT_*` and `$ZPORT_*` a fresh iceoryx2 prefix and free loopback ports per run):")?;
    writeln!(md)?;
    writeln!(md, "```sh no-run")?;
    match &a.commands {
        Some(p) => {
            let c = std::fs::read_to_string(p).with_context(|| p.display().to_string())?;
            md.push_str(c.trim_end());
            md.push('\n');
        }
        None => writeln!(md, "# (commands not given)")?,
    }
    writeln!(md, "```")?;
    writeln!(md)?;
    writeln!(md, "## Models, turbulence, sensors")?;
    writeln!(md)?;
    writeln!(
        md,
        "* **elastic**: the daemon's bundled model: `config/cases/male-uav`, scenario aeroelastic, 6 elastic \
         modes (E01–E06), unsteady aerodynamics by rational-function approximation; the gyro is the plant's \
         `imu` sensor (rates at the IMU node, elastic terms included). Bridge: `{}`",
        a.elastic_ready.trim()
    )?;
    writeln!(
        md,
        "* **rigid**: `aeroplant assemble config/cases/male-uav --scenario flight-dynamics` (quasi-steady \
         rigid body, no elastic modes). Bridge: `{}`",
        a.rigid_ready.trim()
    )?;
    writeln!(
        md,
        "* **turbulence**: `tests/fixtures/daemon/plant.toml` plus `[turbulence] model = \"dryden\", level = \
         \"moderate\", altitude_m = 300` (MIL-F-8785C), the same seed in both runs{}.",
        if a.turbulence.trim().is_empty() { String::new() } else { format!("; the daemon: `{}`", a.turbulence.trim()) }
    )?;
    writeln!(
        md,
        "* **sensor noise**: the bridge's MEMS gyro model (`tools/sitl/src/sensors.rs`): white noise σ = {:.2e} \
         rad/s per sample at {fs:.0} Hz and a constant bias per axis, the same sensor seed in both runs. White \
         noise of that σ has the one-sided PSD 2σ²Δt = {} (rad/s)²/Hz (the horizontal line in the plot).",
        a.gyro_white_std,
        e(floor)
    )?;
    writeln!(md)?;
    writeln!(md, "## PSD method")?;
    writeln!(md)?;
    writeln!(
        md,
        "Welch: the gyro from t = {:.1} s (the turbulence filters start from rest) to the end, {n} samples \
         ({:.1} s) at Δt = {dt} s, mean removed; Hann window, segments of {} samples ({:.3} s), 50 % overlap, \
         {} segments; frequency resolution 1/(segment duration) = {:.4} Hz (the Hann main lobe is twice that); \
         one-sided, per Hz. Each segment's DFT is evaluated directly at the frequency asked for \
         (`aeroplant_controller::report::Welch`), so the value at the E01 frequency is not rounded to a bin.",
        el.t0.max(ri.t0),
        n as f64 * dt,
        a.seg,
        a.seg as f64 * dt,
        w.segments(n),
        w.resolution_hz()
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "Table values: **S(E01)** is the mean PSD over f₁/1.1 … 1.1 f₁ (9 log-spaced points); the \
         **neighbouring band** is the two flanks 0.4–0.6 f₁ and 1.67–2.5 f₁ (log-symmetric about f₁, each the \
         mean of 9 points), and **peak ratio** = S(E01) / √(S(low flank) · S(high flank)): 1 for a spectrum \
         that is locally a power law of any slope, above 1 for a peak. The E01 root is heavily damped \
         (ζ = {zeta:.2}), so its peak is broad and the flanks still hold part of it: the ratio understates the \
         mode rather than overstating it."
    )?;
    writeln!(md)?;
    writeln!(md, "## E01 at the flight condition")?;
    writeln!(md)?;
    writeln!(
        md,
        "`aeroplant analyze config/cases/male-uav --scenario aeroelastic --elastic 6 --json`, named root \
         `elastic:E01` (the aeroelastic root at the case's 50 m/s, not the in-vacuo mode): λ = {:.4} ± {:.4}i \
         1/s, ωn = {wn:.3} rad/s, ζ = {zeta:.3}; damped frequency **f₁ = Im λ / 2π = {f_d:.3} Hz** (used below), \
         natural frequency |λ|/2π = {f_n:.3} Hz{}.",
        a.e01_re,
        a.e01_im,
        match a.e01_in_vacuo_hz {
            Some(f) => format!("; in vacuo {f:.3} Hz (`config/cases/male-uav/README.md`)"),
            None => String::new(),
        }
    )?;
    writeln!(md)?;
    writeln!(md, "## PSD at E01 (f₁ = {f_d:.3} Hz)")?;
    writeln!(md)?;
    writeln!(
        md,
        "| gyro axis | S(E01) elastic [(rad/s)²/Hz] | S(E01) rigid | elastic / rigid | peak ratio elastic | peak ratio rigid | S(E01) elastic / noise level |"
    )?;
    writeln!(md, "|---|---:|---:|---:|---:|---:|---:|")?;
    for r in &rows {
        writeln!(
            md,
            "| {} ({}){} | {} | {} | {:.1} | {:.2} | {:.2} | {:.0} |",
            r.name,
            r.label,
            if r.name == b.name { " **←**" } else { "" },
            e(r.el.s),
            e(r.ri.s),
            r.el.s / r.ri.s,
            r.el.ratio(),
            r.ri.ratio(),
            r.el.s / floor
        )?;
    }
    writeln!(md)?;
    writeln!(md, "Neighbouring bands, (rad/s)²/Hz:")?;
    writeln!(md)?;
    writeln!(md, "| gyro axis | elastic 0.4–0.6 f₁ | elastic 1.67–2.5 f₁ | rigid 0.4–0.6 f₁ | rigid 1.67–2.5 f₁ |")?;
    writeln!(md, "|---|---:|---:|---:|---:|")?;
    for r in &rows {
        writeln!(md, "| {} | {} | {} | {} | {} |", r.name, e(r.el.lo), e(r.el.hi), e(r.ri.lo), e(r.ri.hi))?;
    }
    writeln!(md)?;
    writeln!(md, "![gyro PSD](gyro_psd.png)")?;
    writeln!(md)?;
    writeln!(
        md,
        "The plot: top panel {} (the axis with the largest elastic peak ratio), then the other two axes; \
         blue the elastic run, red the rigid run, green the E01 frequency f₁, magenta the white-noise level of the \
         gyro model.",
        b.name
    )?;
    writeln!(md)?;
    writeln!(md, "## Sensor noise")?;
    writeln!(md)?;
    writeln!(
        md,
        "The gyro noise level is {} (rad/s)²/Hz. Measured mean PSD over {:.1}–{:.1} Hz (far above the rigid \
         and elastic dynamics): {}.",
        e(floor),
        f_hi.0,
        f_hi.1,
        rows.iter()
            .map(|r| format!("{} elastic {} / rigid {}", r.name, e(r.el_high), e(r.ri_high)))
            .collect::<Vec<_>>()
            .join("; ")
    )?;
    writeln!(
        md,
        "At f₁ the elastic {} PSD is {:.0}× ({:.1} dB above) that level, so the E01 peak stands well clear of \
         the sensor noise{}.",
        b.name,
        b.el.s / floor,
        10.0 * (b.el.s / floor).log10(),
        if b.el.s / floor > 10.0 { "" } else { " only marginally: a longer record or a quieter gyro would be needed" }
    )?;
    writeln!(md)?;
    writeln!(md, "## Conclusion")?;
    writeln!(md)?;
    let shows = b.el.ratio() > 1.5 && b.el.s / b.ri.s > 2.0 && b.ri.ratio() < 1.2;
    writeln!(
        md,
        "{}: in the {} gyro, the PSD at f₁ = {f_d:.3} Hz is {} (rad/s)²/Hz with the elastic modes against {} \
         without ({:.1}× more), and {:.2}× its neighbouring band in the elastic run against {:.2}× in the rigid \
         run{}. {}",
        if shows { "E01 is in the gyro PX4 receives" } else { "E01 does NOT show clearly" },
        b.name,
        e(b.el.s),
        e(b.ri.s),
        b.el.s / b.ri.s,
        b.el.ratio(),
        b.ri.ratio(),
        if b.ri.ratio() < 1.2 { " (no peak there)" } else { "" },
        rows.iter()
            .filter(|r| r.name != b.name)
            .map(|r| format!(
                "{}: elastic/rigid {:.1}, peak ratio {:.2} elastic, {:.2} rigid.",
                r.name,
                r.el.s / r.ri.s,
                r.el.ratio(),
                r.ri.ratio()
            ))
            .collect::<Vec<_>>()
            .join(" ")
    )?;
    std::fs::write(a.out.join("README.md"), &md)?;
    for r in &rows {
        println!(
            "{}: S(E01) elastic {} rigid {} ratio {:.2}; peak ratio elastic {:.2} rigid {:.2}; high band elastic {} rigid {}",
            r.name,
            e(r.el.s),
            e(r.ri.s),
            r.el.s / r.ri.s,
            r.el.ratio(),
            r.ri.ratio(),
            e(r.el_high),
            e(r.ri_high)
        );
    }
    println!("noise level {}; wrote {}", e(floor), a.out.display());
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gyro_psd_report: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
