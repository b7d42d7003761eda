//! The HIL doublet report (feature `design`): rigid against elastic time histories, the peak
//! difference table, the transport agreement table, and the PNG plots.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{anyhow, Result};

use aeroplant::plot::{panels_png, Series};

use crate::{HeadingIntegrator, Kinematics, Trajectory};

/// A named time history (derived signals such as ψ included).
#[derive(Debug, Clone)]
pub struct Signal {
    pub name: String,
    pub unit: &'static str,
    /// Display scale (rad → deg).
    pub scale: f64,
    pub display_unit: &'static str,
    pub t: Vec<f64>,
    pub v: Vec<f64>,
}

/// ψ from the recorded p and r (trapezoidal; the plant does not output heading).
pub fn heading(t: &Trajectory, k: Kinematics) -> Result<Vec<f64>> {
    let p = t.output("p").ok_or_else(|| anyhow!("no output p"))?;
    let r = t.output("r").ok_or_else(|| anyhow!("no output r"))?;
    let dt = t.dt_ns as f64 * 1e-9;
    let mut h = HeadingIntegrator::new(k);
    Ok(p.iter().zip(&r).map(|(&p, &r)| h.update(p, r, dt)).collect())
}

/// The signals of the report for one run: θ, q, φ, ψ, p, r, u, w, β and the actual
/// deflections `delta_<surface>`.
pub fn signals(t: &Trajectory, k: Kinematics) -> Result<Vec<Signal>> {
    let time: Vec<f64> = (0..t.len()).map(|i| t.time_s(i)).collect();
    let deg = 180.0 / std::f64::consts::PI;
    let mut out = Vec::new();
    let mut add = |name: &str, unit: &'static str, scale: f64, du: &'static str, v: Vec<f64>| {
        out.push(Signal { name: name.to_string(), unit, scale, display_unit: du, t: time.clone(), v });
    };
    let get = |n: &str| t.output(n).ok_or_else(|| anyhow!("no output {n}"));
    add("theta", "rad", deg, "deg", get("theta")?);
    add("q", "rad/s", deg, "deg/s", get("q")?);
    add("phi", "rad", deg, "deg", get("phi")?);
    add("psi", "rad", deg, "deg", heading(t, k)?);
    add("p", "rad/s", deg, "deg/s", get("p")?);
    add("r", "rad/s", deg, "deg/s", get("r")?);
    add("u", "m/s", 1.0, "m/s", get("u")?);
    add("w", "m/s", 1.0, "m/s", get("w")?);
    add("beta", "rad", deg, "deg", get("beta")?);
    for s in &t.surfaces {
        let n = format!("delta_{s}");
        add(&n, "rad", deg, "deg", get(&n)?);
    }
    Ok(out)
}

/// One row of the peak-difference table.
#[derive(Debug, Clone)]
pub struct PeakRow {
    pub name: String,
    pub display_unit: &'static str,
    /// max |rigid|, max |elastic|, max |elastic − rigid| (display units).
    pub peak_rigid: f64,
    pub peak_elastic: f64,
    pub peak_diff: f64,
    /// Time of the largest difference, s.
    pub t_peak_diff: f64,
    /// peak_diff / max(peak_rigid, peak_elastic).
    pub rel: f64,
    /// (peak_elastic − peak_rigid) / peak_rigid.
    pub peak_change: f64,
}

pub fn peak_table(rigid: &[Signal], elastic: &[Signal]) -> Vec<PeakRow> {
    rigid
        .iter()
        .filter_map(|r| {
            let e = elastic.iter().find(|e| e.name == r.name)?;
            let n = r.v.len().min(e.v.len());
            let amax = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let (mut d, mut td) = (0.0f64, 0.0);
            for i in 0..n {
                let x = (e.v[i] - r.v[i]).abs();
                if x > d {
                    (d, td) = (x, r.t[i]);
                }
            }
            let (pr, pe) = (amax(&r.v[..n]) * r.scale, amax(&e.v[..n]) * r.scale);
            let d = d * r.scale;
            let big = pr.max(pe);
            Some(PeakRow {
                name: r.name.clone(),
                display_unit: r.display_unit,
                peak_rigid: pr,
                peak_elastic: pe,
                peak_diff: d,
                t_peak_diff: td,
                rel: if big > 0.0 { d / big } else { 0.0 },
                peak_change: if pr > 0.0 { (pe - pr) / pr } else { f64::INFINITY },
            })
        })
        .collect()
}

fn series(name: &str, s: &Signal) -> Series {
    Series { name: name.to_string(), points: s.t.iter().zip(&s.v).map(|(&t, &v)| (t, v * s.scale)).collect() }
}

fn find<'a>(v: &'a [Signal], n: &str) -> Result<&'a Signal> {
    v.iter().find(|s| s.name == n).ok_or_else(|| anyhow!("no signal {n}"))
}

/// Stacked panels of `names`, rigid against elastic (θ also with its reference).
pub fn plot(
    path: &Path,
    title: &str,
    names: &[&str],
    rigid: &[Signal],
    elastic: &[Signal],
    theta_ref: Option<&Signal>,
) -> Result<()> {
    aeroplant::plot::init_fonts();
    let mut panels = Vec::new();
    for n in names {
        let (r, e) = (find(rigid, n)?, find(elastic, n)?);
        let mut s = vec![series("rigid (flight dynamics)", r), series("aeroelastic, 6 elastic modes", e)];
        if *n == "theta" {
            if let Some(tr) = theta_ref {
                s.push(series("theta_ref", tr));
            }
        }
        panels.push((format!("{n} [{}]", r.display_unit), s));
    }
    panels_png(path, title, "t [s]", &panels).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// Peaks below this (display units: deg, deg/s, m/s) count as not excited.
pub const NOT_EXCITED: f64 = 1e-6;

impl PeakRow {
    /// Neither run moves this signal beyond rounding level.
    pub fn not_excited(&self) -> bool {
        self.peak_rigid.max(self.peak_elastic) < NOT_EXCITED
    }
}

fn num(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 {
        format!("{x:.2e}")
    } else {
        format!("{x:.4}")
    }
}

/// Markdown of the peak table.
pub fn peak_table_md(rows: &[PeakRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| signal | unit | peak rigid | peak elastic | peak change | peak \\|elastic − rigid\\| | at t [s] | relative diff |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let (change, rel) = if r.not_excited() {
            ("not excited".to_string(), "—".to_string())
        } else {
            (format!("{:+.1} %", 100.0 * r.peak_change), format!("{:.1} %", 100.0 * r.rel))
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.3} | {} |",
            r.name.replace('_', "\\_"),
            r.display_unit,
            num(r.peak_rigid),
            num(r.peak_elastic),
            change,
            num(r.peak_diff),
            r.t_peak_diff,
            rel
        );
    }
    s
}

/// Welch's estimate of a one-sided power spectral density: Hann window, segments of `seg`
/// samples at 50 % overlap, each segment's DFT evaluated directly at the asked frequency (a
/// rotating phasor, so any frequency, not only the FFT bins), averaged over the segments.
#[derive(Debug, Clone)]
pub struct Welch {
    /// Sample interval, s.
    pub dt: f64,
    /// Segment length, samples.
    pub seg: usize,
    window: Vec<f64>,
    power: f64,
}

impl Welch {
    pub fn new(dt: f64, seg: usize) -> Self {
        let window: Vec<f64> =
            (0..seg).map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / seg as f64).cos()).collect();
        let power = window.iter().map(|w| w * w).sum();
        Self { dt, seg, window, power }
    }

    /// Frequency resolution of one segment, Hz (1 / segment duration).
    pub fn resolution_hz(&self) -> f64 {
        1.0 / (self.seg as f64 * self.dt)
    }

    /// Number of segments in `n` samples.
    pub fn segments(&self, n: usize) -> usize {
        if n < self.seg {
            0
        } else {
            (n - self.seg) / (self.seg / 2) + 1
        }
    }

    /// One-sided PSD of `x` at angular frequency `omega` (rad/s), per rad/s (units of x² s/rad).
    pub fn at_rad_s(&self, x: &[f64], omega: f64) -> f64 {
        let (c, s) = ((omega * self.dt).cos(), (omega * self.dt).sin());
        let (mut total, mut segs, mut start) = (0.0, 0usize, 0usize);
        while start + self.seg <= x.len() {
            // Rotating phasor e^{−iωt}.
            let (mut pr, mut pi) = (1.0, 0.0);
            let (mut re, mut im) = (0.0, 0.0);
            for (v, w) in x[start..start + self.seg].iter().zip(&self.window) {
                let v = v * w;
                re += v * pr;
                im -= v * pi;
                let npr = pr * c - pi * s;
                pi = pr * s + pi * c;
                pr = npr;
            }
            total += re * re + im * im;
            segs += 1;
            start += self.seg / 2;
        }
        if segs == 0 {
            return f64::NAN;
        }
        total / segs as f64 * 2.0 * self.dt / (self.power * 2.0 * std::f64::consts::PI)
    }

    /// One-sided PSD of `x` at `f_hz`, per Hz (units of x²/Hz).
    pub fn at_hz(&self, x: &[f64], f_hz: f64) -> f64 {
        2.0 * std::f64::consts::PI * self.at_rad_s(x, 2.0 * std::f64::consts::PI * f_hz)
    }
}
