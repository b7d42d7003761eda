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

/// (name, damped frequency Hz) of "NAME:RE:IM,…".
fn parse_roots(s: &str) -> Result<Vec<(String, f64)>> {
    s.split(',')
        .filter(|x| !x.trim().is_empty())
        .map(|x| {
            let f: Vec<&str> = x.trim().split(':').collect();
            match f[..] {
                [n, _, im] => Ok((n.to_string(), im.parse::<f64>()? / (2.0 * PI))),
                _ => bail!("--roots: '{x}' is not NAME:RE:IM"),
            }
        })
        .collect()
}

/// Where the elastic PSD `x` exceeds the rigid `y` most over 1 Hz … `hi`: (Hz, PSD of x, PSD of y).
fn largest_excess(w: &Welch, x: &[f64], y: &[f64], hi: f64) -> (f64, f64, f64) {
    log_grid(1.0, hi, 600)
        .into_iter()
        .map(|f| (f, w.at_hz(x, f), w.at_hz(y, f)))
        .fold((0.0, 0.0, f64::INFINITY), |m, p| if p.1 / p.2 > m.1 / m.2 { p } else { m })
}

fn run(a: Args) -> Result<()> {
    std::fs::create_dir_all(&a.out)?;
    let el = read_log(&a.elastic, a.skip_s)?;
    let ri = read_log(&a.rigid, a.skip_s)?;
    let one = a.e01_only.as_ref().map(|p| read_log(p, a.skip_s)).transpose()?;
    for l in std::iter::once(&ri).chain(&one) {
        if (el.dt - l.dt).abs() > 1e-12 {
            bail!("the logs have different sample intervals ({} s, {} s)", el.dt, l.dt);
        }
    }
    let roots = parse_roots(&a.roots)?;
    let dt = el.dt;
    let w = Welch::new(dt, a.seg);
    let n = std::iter::once(&ri).chain(&one).fold(el.axes[0].len(), |n, l| n.min(l.axes[0].len()));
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
        one: Option<AtMode>,
        el_high: f64,
        ri_high: f64,
        /// Where the elastic PSD exceeds the rigid one most, 1–20 Hz: (Hz, elastic PSD).
        peak: (f64, f64),
        /// The rigid PSD there.
        peak_rigid: f64,
    }
    let rows: Vec<Row> = (0..3)
        .map(|k| {
            let (x, y) = (&el.axes[k][..n], &ri.axes[k][..n]);
            let (fp, sp, rp) = largest_excess(&w, x, y, 20.0);
            Row {
                name: AXES[k].1,
                label: AXES[k].2,
                el: AtMode::new(&w, x, f_d),
                ri: AtMode::new(&w, y, f_d),
                one: one.as_ref().map(|l| AtMode::new(&w, &l.axes[k][..n], f_d)),
                el_high: band(&w, x, f_hi.0, f_hi.1),
                ri_high: band(&w, y, f_hi.0, f_hi.1),
                peak: (fp, sp),
                peak_rigid: rp,
            }
        })
        .collect();
    // The axis where E01 shows most: the largest elastic / rigid PSD at f₁.
    let gain = |r: &Row| r.el.s / r.ri.s;
    let best = (0..3).max_by(|&i, &j| gain(&rows[i]).total_cmp(&gain(&rows[j]))).unwrap_or(1);
    let b = &rows[best];
    let nearest = |f: f64| -> String {
        roots
            .iter()
            .min_by(|x, y| (x.1 - f).abs().total_cmp(&(y.1 - f).abs()))
            .map(|(n, fr)| format!("{n} ({fr:.2} Hz)"))
            .unwrap_or_else(|| "—".into())
    };

    // --- plot ---
    let grid = log_grid(0.2, 0.98 * f_nyq, 400);
    let mut order = vec![best];
    order.extend((0..3).filter(|&k| k != best));
    let mut panels = Vec::new();
    for &k in &order {
        let curve =
            |v: &[f64]| -> Vec<(f64, f64)> { grid.iter().map(|&f| (f.log10(), w.at_hz(v, f).log10())).collect() };
        let mut s = vec![
            Series { name: "aeroelastic, 6 elastic modes (bundled)".into(), points: curve(&el.axes[k][..n]) },
            Series { name: "rigid flight dynamics".into(), points: curve(&ri.axes[k][..n]) },
        ];
        if let Some(l) = &one {
            s.push(Series { name: "aeroelastic, E01 only".into(), points: curve(&l.axes[k][..n]) });
        }
        let (ymin, ymax) = s
            .iter()
            .flat_map(|s| &s.points)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, v)| (a.min(v), b.max(v)));
        let lf = f_d.log10();
        let (x0, x1) = (grid[0].log10(), grid[grid.len() - 1].log10());
        s.push(Series { name: format!("E01 {f_d:.3} Hz"), points: vec![(lf, ymin), (lf, ymax)] });
        s.push(Series {
            name: "gyro white-noise level".into(),
            points: vec![(x0, floor.log10()), (x1, floor.log10())],
        });
        panels.push((format!("{} ({}): log10 PSD [(rad/s)²/Hz]", AXES[k].1, AXES[k].0), s));
    }
    panels_png(
        &a.out.join("gyro_psd.png"),
        "gyro sent to PX4 (HIL_SENSOR) in moderate Dryden turbulence: Welch PSD",
        "log10 f [Hz]",
        &panels,
    )
    .map_err(|e| anyhow!(e))?;

    // --- README ---
    let mut md = String::new();
    writeln!(md, "# Does the gyro PX4 receives show the first wing-bending mode?")?;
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
         HIL_SENSOR. The gyro of those messages is analysed for the plant running the bundled aeroelastic \
         model (6 elastic modes) and the rigid flight-dynamics model of the same case{}.",
        if one.is_some() {
            ", and, to isolate E01, an aeroelastic model with E01 as its only elastic mode"
        } else {
            ""
        }
    )?;
    writeln!(md)?;
    writeln!(md, "## What was run")?;
    writeln!(md)?;
    writeln!(
        md,
        "`tools/reports/gyro_psd/run.sh` (from the repository root; `$WORK` is its scratch directory, \
         `$ID_*`, `$PREFIX_*`, `$PORT_*` and `$ZPORT_*` a fresh plant id, iceoryx2 prefix and free loopback \
         ports per run, `$DAEMON` the run's daemon):"
    )?;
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
         modes (E01–E06), unsteady aerodynamics by rational-function approximation. Bridge: `{}`",
        a.elastic_ready.trim()
    )?;
    writeln!(
        md,
        "* **rigid**: `aeroplant assemble config/cases/male-uav --scenario flight-dynamics` (quasi-steady \
         rigid body, no elastic modes; it has the `imu` sensor outputs too, without elastic terms). Bridge: `{}`",
        a.rigid_ready.trim()
    )?;
    if one.is_some() {
        writeln!(
            md,
            "* **E01 only**: `aeroplant assemble config/cases/male-uav --scenario aeroelastic --elastic 1`{}.",
            a.e01_only_root.as_deref().map(|r| format!(" (its elastic:E01 root: {r} 1/s)")).unwrap_or_default()
        )?;
    }
    writeln!(
        md,
        "* In every run the gyro is the plant's `imu` sensor (rates at the IMU, a fuselage node at \
         (0.016, 0, −0.010) m near the c.g., elastic terms included where the model has elastic modes)."
    )?;
    writeln!(
        md,
        "* **turbulence**: `tests/fixtures/daemon/plant.toml` plus `[turbulence] model = \"dryden\", level = \
         \"moderate\", altitude_m = 300` (MIL-F-8785C), the same seed in every run{}.",
        if a.turbulence.trim().is_empty() { String::new() } else { format!("; the daemon: `{}`", a.turbulence.trim()) }
    )?;
    writeln!(
        md,
        "* **sensor noise**: the bridge's MEMS gyro model (`tools/sitl/src/sensors.rs`): white noise σ = {:.2e} \
         rad/s per sample at {fs:.0} Hz and a constant bias per axis, the same sensor seed in every run. White \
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
        "Table values: **S(f₁)** is the mean PSD over f₁/1.1 … 1.1 f₁ (9 log-spaced points); the \
         **neighbouring band** is the two flanks 0.4–0.6 f₁ and 1.67–2.5 f₁ (log-symmetric about f₁, each the \
         mean of 9 points), and **peak ratio** = S(f₁) / √(S(low flank) · S(high flank)): 1 for a spectrum \
         that is locally a power law of any slope, above 1 for a peak at f₁, below 1 for a dip (or when the \
         upper flank holds another mode's peak: E02/E03 at about 6 Hz sit just above it)."
    )?;
    writeln!(md)?;
    writeln!(md, "## E01 at the flight condition")?;
    writeln!(md)?;
    writeln!(
        md,
        "`aeroplant analyze config/cases/male-uav --scenario aeroelastic --elastic 6 --json`, named root \
         `elastic:E01` (the aeroelastic root at the case's 50 m/s, not the in-vacuo mode): λ = {:.4} ± {:.4}i \
         1/s, ωn = {wn:.3} rad/s, ζ = {zeta:.3}; damped frequency **f₁ = Im λ / 2π = {f_d:.3} Hz** (used below), \
         natural frequency |λ|/2π = {f_n:.3} Hz{}. With ζ = {zeta:.2} (aerodynamic damping; 0.02 structural) \
         the mode's response is a broad hump, not a sharp line: its half-power width is about 2ζ f₁ = {:.1} Hz.",
        a.e01_re,
        a.e01_im,
        match a.e01_in_vacuo_hz {
            Some(f) => format!("; in vacuo {f:.3} Hz (`config/cases/male-uav/README.md`)"),
            None => String::new(),
        },
        2.0 * zeta * f_n
    )?;
    writeln!(md)?;
    writeln!(md, "## PSD at E01 (f₁ = {f_d:.3} Hz)")?;
    writeln!(md)?;
    let one_cols = one.is_some();
    writeln!(
        md,
        "| gyro axis | S(f₁) elastic [(rad/s)²/Hz] | S(f₁) rigid | elastic / rigid | peak ratio elastic | peak ratio rigid |{} S(f₁) elastic / noise level |",
        if one_cols { " S(f₁) E01 only | E01 only / rigid | peak ratio E01 only |" } else { "" }
    )?;
    writeln!(md, "|---|---:|---:|---:|---:|---:|{}---:|", if one_cols { "---:|---:|---:|" } else { "" })?;
    for r in &rows {
        writeln!(
            md,
            "| {} ({}){} | {} | {} | {:.2} | {:.2} | {:.2} |{} {:.0} |",
            r.name,
            r.label,
            if r.name == b.name { " **←**" } else { "" },
            e(r.el.s),
            e(r.ri.s),
            r.el.s / r.ri.s,
            r.el.ratio(),
            r.ri.ratio(),
            r.one.map(|o| format!(" {} | {:.2} | {:.2} |", e(o.s), o.s / r.ri.s, o.ratio())).unwrap_or_default(),
            r.el.s / floor
        )?;
    }
    writeln!(md)?;
    writeln!(md, "Neighbouring bands, (rad/s)²/Hz:")?;
    writeln!(md)?;
    writeln!(
        md,
        "| gyro axis | elastic 0.4–0.6 f₁ | elastic 1.67–2.5 f₁ | rigid 0.4–0.6 f₁ | rigid 1.67–2.5 f₁ |{}",
        if one_cols { " E01 only 0.4–0.6 f₁ | E01 only 1.67–2.5 f₁ |" } else { "" }
    )?;
    writeln!(md, "|---|---:|---:|---:|---:|{}", if one_cols { "---:|---:|" } else { "" })?;
    for r in &rows {
        writeln!(
            md,
            "| {} | {} | {} | {} | {} |{}",
            r.name,
            e(r.el.lo),
            e(r.el.hi),
            e(r.ri.lo),
            e(r.ri.hi),
            r.one.map(|o| format!(" {} | {} |", e(o.lo), e(o.hi))).unwrap_or_default()
        )?;
    }
    writeln!(md)?;
    writeln!(md, "Where the elastic run's PSD exceeds the rigid run's most, 1–20 Hz, per axis:")?;
    writeln!(md)?;
    writeln!(
        md,
        "| gyro axis | frequency [Hz] | nearest aeroelastic root | PSD elastic | PSD rigid there | elastic / rigid |"
    )?;
    writeln!(md, "|---|---:|---|---:|---:|---:|")?;
    for r in &rows {
        writeln!(
            md,
            "| {} | {:.2} | {} | {} | {} | {:.0} |",
            r.name,
            r.peak.0,
            nearest(r.peak.0),
            e(r.peak.1),
            e(r.peak_rigid),
            r.peak.1 / r.peak_rigid
        )?;
    }
    writeln!(md)?;
    writeln!(md, "![gyro PSD](gyro_psd.png)")?;
    writeln!(md)?;
    writeln!(
        md,
        "The plot: top panel {} (the axis with the largest elastic / rigid PSD at f₁), then the other two axes; \
         blue the elastic run, red the rigid run{}, then the E01 frequency f₁ (vertical) and the white-noise \
         level of the gyro model (horizontal).",
        b.name,
        if one_cols { ", green the E01-only run" } else { "" }
    )?;
    writeln!(md)?;
    writeln!(md, "## Sensor noise")?;
    writeln!(md)?;
    writeln!(
        md,
        "The gyro noise level is {} (rad/s)²/Hz. Measured mean PSD over {:.1}–{:.1} Hz: {}; the rigid run sits \
         on the noise level there, the elastic one a little above it (the tails of the elastic modes).",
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
        "At f₁ every run's {} PSD is far above that level (elastic {:.0}×, rigid {:.0}×, {:.0} and {:.0} dB): \
         the noise hides nothing at E01. What hides E01 is the rigid-body response to the turbulence itself.",
        b.name,
        b.el.s / floor,
        b.ri.s / floor,
        10.0 * (b.el.s / floor).log10(),
        10.0 * (b.ri.s / floor).log10()
    )?;
    writeln!(md)?;
    writeln!(md, "## Conclusion")?;
    writeln!(md)?;
    let peak = b.el.ratio() > 1.2;
    writeln!(
        md,
        "In the {} gyro (where E01 shows most), the PSD at f₁ = {f_d:.3} Hz is {} (rad/s)²/Hz with the elastic \
         modes against {} without: {:.2}× the rigid value{}. {}",
        b.name,
        e(b.el.s),
        e(b.ri.s),
        b.el.s / b.ri.s,
        if peak {
            format!(", and {:.2}× its neighbouring band (rigid {:.2}×): a peak at E01", b.el.ratio(), b.ri.ratio())
        } else {
            format!(
                ", but only {:.2}× its neighbouring band (rigid {:.2}×): no distinct peak at E01, a broad shoulder \
                 where the elastic spectrum leaves the rigid one",
                b.el.ratio(),
                b.ri.ratio()
            )
        },
        match b.one {
            Some(o) => format!(
                "E01 alone (the one-mode model) gives {:.2}× the rigid value at f₁, peak ratio {:.2}.",
                o.s / b.ri.s,
                o.ratio()
            ),
            None => String::new(),
        }
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "The elastic terms the gyro carries are plain in the spectrum, but as the peaks of {}, not of E01: \
         the IMU sits on the fuselage near the c.g., where the symmetric wing bending E01 (ζ = {zeta:.2}) \
         rotates the structure little, while the fuselage bending and torsion modes rotate it directly. The \
         other axes at f₁: {}",
        rows.iter()
            .map(|r| format!("{} {} ({:.0}× rigid)", r.name, nearest(r.peak.0), r.peak.1 / r.peak_rigid))
            .collect::<Vec<_>>()
            .join(", "),
        rows.iter()
            .filter(|r| r.name != b.name)
            .map(|r| format!(
                "{} elastic / rigid {:.2}, peak ratio {:.2} elastic, {:.2} rigid.",
                r.name,
                r.el.s / r.ri.s,
                r.el.ratio(),
                r.ri.ratio()
            ))
            .collect::<Vec<_>>()
            .join(" ")
    )?;
    if let Some(o) = b.one {
        let p = &rows[0];
        writeln!(md)?;
        writeln!(
            md,
            "Not all of the elastic-vs-rigid difference is elastic: the rigid model is quasi-steady, the \
             aeroelastic ones have unsteady (lag-state) aerodynamics. The E01-only run shows it: in {} its PSD at \
             f₁ is {:.2}× the rigid value although the symmetric E01 does not drive {}; in {} it is {:.2}×. The \
             ratio to the rigid model therefore mixes E01 with the change of aerodynamic model and does not \
             measure E01's share of the {:.2}× in {} on its own.",
            p.name,
            p.one.map(|x| x.s / p.ri.s).unwrap_or(f64::NAN),
            p.name,
            b.name,
            o.s / b.ri.s,
            b.el.s / b.ri.s,
            b.name
        )?;
    }
    std::fs::write(a.out.join("README.md"), &md)?;
    for r in &rows {
        println!(
            "{}: S(E01) elastic {} rigid {} ratio {:.2}; peak ratio elastic {:.2} rigid {:.2}{}; high band elastic {} rigid {}; highest peak {:.2} Hz ({}) {:.0}x rigid",
            r.name,
            e(r.el.s),
            e(r.ri.s),
            r.el.s / r.ri.s,
            r.el.ratio(),
            r.ri.ratio(),
            r.one.map(|o| format!("; E01 only {} ({:.2}x rigid, peak ratio {:.2})", e(o.s), o.s / r.ri.s, o.ratio())).unwrap_or_default(),
            e(r.el_high),
            e(r.ri_high),
            r.peak.0,
            nearest(r.peak.0),
            r.peak.1 / r.peak_rigid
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
