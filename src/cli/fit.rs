//! `aeroplant fit CASE_DIR [--entries ROW:COL,...] [--plot argand.png] [--json]`: fit the RFA
//! of a scenario's modes and report its quality per element and per k (text or JSON), with an
//! Argand (Re–Im) PNG of chosen entries: tabulated points against the fitted curve.

use std::path::Path;

use anyhow::{anyhow, bail, Result};

use crate::analysis::gate::GateReport;
use crate::cli::model_args::{self, ModelArgs};
use crate::rfa;
use crate::unified::aeroelastic::Prepared;

/// Fit and return (prepared, row names, column names): exactly the fit `assemble` and `run`
/// give the same case and flags ([`crate::spec::fit_gated`]: the lag count chosen by the fit
/// gate, `--strict` refusing a model above the gate's thresholds).
pub fn fit_case(case_dir: &Path, args: &ModelArgs) -> Result<(Prepared, GateReport, Vec<String>, Vec<String>)> {
    let l = model_args::load(case_dir)?;
    let Some(mats) = &l.matrices else { bail!("case '{}' has no aero tables to fit", l.case.name) };
    let spec = args.spec()?;
    if spec.at.is_some() {
        anyhow::bail!(
            "--at: the fit does not depend on the flight condition (it approximates Q(ik)); use it with analyze, assemble or flutter"
        );
    }
    let (prep, gate) = crate::spec::fit_gated(&l, mats, &spec, spec.scenario_for(&l.case), spec.elastic.clone())?;

    let rows: Vec<String> = prep.mode_idx.iter().map(|&i| l.case.modes[i].name.clone()).collect();
    let mut cols = rows.clone();
    cols.extend(l.case.surfaces.iter().cloned());
    Ok((prep, gate, rows, cols))
}

/// Parse `ROW:COL,...` against the names.
pub fn parse_entries(spec: &str, rows: &[String], cols: &[String]) -> Result<Vec<(usize, usize)>> {
    spec.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|e| {
            let (r, c) = e.split_once(':').ok_or_else(|| anyhow!("--entries: '{e}' is not ROW:COL"))?;
            let ri = rows
                .iter()
                .position(|x| x == r.trim())
                .ok_or_else(|| anyhow!("--entries: no row '{r}' (rows: {})", rows.join(", ")))?;
            let ci = cols
                .iter()
                .position(|x| x == c.trim())
                .ok_or_else(|| anyhow!("--entries: no column '{c}' (columns: {})", cols.join(", ")))?;
            Ok((ri, ci))
        })
        .collect()
}

/// Argand plots of the entries into a PNG grid.
pub fn argand_png(
    path: &Path,
    prep: &Prepared,
    entries: &[(usize, usize)],
    rows: &[String],
    cols: &[String],
) -> Result<()> {
    use plotters::prelude::*;
    crate::plot::init_fonts();
    let ncol = entries.len().clamp(1, 3);
    let nrow = entries.len().div_ceil(ncol).max(1);
    let root = BitMapBackend::new(path, (420 * ncol as u32, 380 * nrow as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let root = root
        .titled(&format!("RFA fit ({}, lag roots {:?})", prep.report.method, prep.report.lag_roots), ("sans-serif", 18))
        .map_err(|e| anyhow!("{e}"))?;
    for (&(i, j), area) in entries.iter().zip(root.split_evenly((nrow, ncol)).iter()) {
        let (data, dense) = rfa::argand_series(&prep.table, &prep.rfa, i, j, 200);
        let all: Vec<(f64, f64)> =
            data.iter().chain(dense.iter()).copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
        let (mut x0, mut x1, mut y0, mut y1) =
            all.iter().fold((f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.0), a.1.max(p.0), a.2.min(p.1), a.3.max(p.1))
            });
        let pad = ((x1 - x0).max(y1 - y0) * 0.08).max(1e-12);
        (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
        let err = prep.report.element_error.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f64::NAN);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("Q[{}, {}]  max err {:.2e}", rows[i], cols[j], err), ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow!("{e}"))?;
        chart.configure_mesh().x_desc("Re").y_desc("Im").draw().map_err(|e| anyhow!("{e}"))?;
        chart
            .draw_series(LineSeries::new(dense.iter().copied(), BLUE.stroke_width(2)))
            .map_err(|e| anyhow!("{e}"))?
            .label("fit")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLUE));
        chart
            .draw_series(data.iter().map(|&p| Circle::new(p, 4, RED.filled())))
            .map_err(|e| anyhow!("{e}"))?
            .label("table")
            .legend(|(x, y)| Circle::new((x + 9, y), 4, RED.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
    }
    root.present().map_err(|e| anyhow!("{}: {e}", path.display()))?;
    Ok(())
}

/// Default entries: the three worst elements of the report.
pub fn default_entries(prep: &Prepared) -> Vec<(usize, usize)> {
    let mut v: Vec<(usize, usize)> = Vec::new();
    for w in &prep.report.worst {
        if !v.contains(&(w.row, w.col)) {
            v.push((w.row, w.col));
        }
        if v.len() == 3 {
            break;
        }
    }
    v
}
