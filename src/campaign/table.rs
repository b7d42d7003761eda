//! The results table's text: CSV (RFC 4180: a comma-separated header line, then one line per
//! run; a cell holding a comma, a quote or a line break is quoted, quotes doubled), which pandas
//! (`pd.read_csv`) and polars (`pl.read_csv`) read directly. Columns: `run`, the run's
//! parameters ([`super::runs::PARAM_COLUMNS`]; empty where one does not apply), `steps`,
//! `saturated_steps`, `diverged_at` (empty unless the plant diverged), then the per-signal
//! statistics of [`super::summary`]. Floats are Rust's shortest round-trip form, so a value read
//! back is bit-identical.

use super::runs::{Run, PARAM_COLUMNS};
use crate::runtime::simulate::SimOutput;

/// The columns of the table before the per-signal statistics.
pub fn leading_columns() -> Vec<String> {
    let mut h = vec!["run".to_string()];
    h.extend(PARAM_COLUMNS.iter().map(|s| s.to_string()));
    h.extend(["steps", "saturated_steps", "diverged_at"].map(String::from));
    h
}

/// One CSV cell.
pub fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One CSV line (with its `\n`).
pub fn line<S: AsRef<str>>(cells: &[S]) -> String {
    let mut s = cells.iter().map(|c| field(c.as_ref())).collect::<Vec<_>>().join(",");
    s.push('\n');
    s
}

/// The header line for the statistics columns `stats`.
pub fn header(stats: &[String]) -> String {
    let mut h = leading_columns();
    h.extend(stats.iter().cloned());
    line(&h)
}

/// A run's line: its id and parameters, the run's step counts, and its statistics cells.
pub fn row(run: &Run, sim: &SimOutput, stats: &[String]) -> String {
    let mut cells = vec![run.id.clone()];
    cells.extend(run.param_cells());
    cells.push(sim.rows.len().to_string());
    cells.push(sim.saturated_steps.to_string());
    cells.push(sim.diverged_at.map(|k| k.to_string()).unwrap_or_default());
    cells.extend(stats.iter().cloned());
    line(&cells)
}

/// The run id of a table line (the first cell; ids are never quoted).
pub fn run_id(line: &str) -> &str {
    line.split(',').next().unwrap_or_default()
}

#[cfg(test)]
mod tests {
    #[test]
    fn cells_with_commas_and_quotes_are_quoted() {
        assert_eq!(super::line(&["r0001", "a,b", "say \"x\"", ""]), "r0001,\"a,b\",\"say \"\"x\"\"\",\n");
        assert_eq!(super::run_id("r0001,\"a,b\"\n"), "r0001");
    }
}
