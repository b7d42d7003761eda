//! A run's recording reduced to the results table's per-signal statistics. For every plant
//! output x (the recording's output columns: stability-axis states, modal coordinates, surface
//! deflections, sensors, gust angles), over the recorded rows i = 1..n (t_i = i·dt):
//!
//! * `<x>_peak`: max |x_i|; `<x>_t_peak_s`: the first t_i where it is reached;
//! * `<x>_rms`: sqrt(Σ x_i² / n);
//! * `<x>_exc_<L>` for each absolute level L the spec gives for x, else `<x>_exc_<f>pk` for each
//!   default fraction f (level L = f · peak of this run): the upcrossings of |x| through L, the
//!   number of i ≥ 2 with |x_{i−1}| ≤ L < |x_i|.

use super::spec::Exceedance;
use super::CampaignError;
use crate::runtime::record::RecordRow;

/// A level of one signal.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Level {
    Absolute(f64),
    OfPeak(f64),
}

/// The statistics columns of a plant's outputs under an exceedance spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Columns {
    /// Output names, in value order.
    signals: Vec<String>,
    levels: Vec<Vec<Level>>,
}

impl Columns {
    /// Columns for `signals`; a signal the exceedance levels name that the plant lacks is an
    /// error naming the spec file and key.
    pub fn new(signals: &[String], ex: &Exceedance, spec_file: &str) -> Result<Self, CampaignError> {
        if let Some(s) = ex.levels.keys().find(|s| !signals.contains(s)) {
            return Err(CampaignError::Spec {
                file: spec_file.to_string(),
                key: format!("exceedance.levels.{s}"),
                message: format!("the plant has no output '{s}' (outputs: {})", signals.join(", ")),
            });
        }
        let levels = signals
            .iter()
            .map(|s| match ex.levels.get(s) {
                Some(l) => l.iter().map(|&v| Level::Absolute(v)).collect(),
                None => ex.default_fractions.iter().map(|&f| Level::OfPeak(f)).collect(),
            })
            .collect();
        Ok(Self { signals: signals.to_vec(), levels })
    }

    /// The column names, in row order.
    pub fn names(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (s, levels) in self.signals.iter().zip(&self.levels) {
            out.extend([format!("{s}_peak"), format!("{s}_t_peak_s"), format!("{s}_rms")]);
            for l in levels {
                out.push(match l {
                    Level::Absolute(v) => format!("{s}_exc_{v:?}"),
                    Level::OfPeak(f) => format!("{s}_exc_{f:?}pk"),
                });
            }
        }
        out
    }

    /// The cells of a run's rows (shortest round-trip floats; counts as integers). One pass
    /// over the rows for every signal's peak, time of peak and RMS, a second for the
    /// exceedances (their levels may be fractions of the peak): row-major, so a long run's rows
    /// are read twice in memory order, not once per signal.
    pub fn cells(&self, rows: &[RecordRow]) -> Vec<String> {
        let ns = self.levels.len();
        let (mut peak, mut t_peak, mut sq) = (vec![0.0f64; ns], vec![f64::NAN; ns], vec![0.0f64; ns]);
        for r in rows {
            let t = r.sim_time_ns as f64 * 1e-9;
            for j in 0..ns {
                let v = r.y[j];
                let a = v.abs();
                sq[j] += v * v;
                if a > peak[j] || t_peak[j].is_nan() {
                    peak[j] = a;
                    t_peak[j] = t;
                }
            }
        }
        let level: Vec<Vec<f64>> = self
            .levels
            .iter()
            .zip(&peak)
            .map(|(ls, &p)| {
                ls.iter()
                    .map(|l| match *l {
                        Level::Absolute(v) => v,
                        Level::OfPeak(f) => f * p,
                    })
                    .collect()
            })
            .collect();
        let mut count: Vec<Vec<usize>> = level.iter().map(|l| vec![0; l.len()]).collect();
        for w in rows.windows(2) {
            for j in 0..ns {
                let (a, b) = (w[0].y[j].abs(), w[1].y[j].abs());
                for (c, &l) in count[j].iter_mut().zip(&level[j]) {
                    if a <= l && b > l {
                        *c += 1;
                    }
                }
            }
        }
        let mut out = Vec::new();
        for j in 0..ns {
            let rms = if rows.is_empty() { f64::NAN } else { (sq[j] / rows.len() as f64).sqrt() };
            out.extend([format!("{:?}", peak[j]), format!("{:?}", t_peak[j]), format!("{rms:?}")]);
            out.extend(count[j].iter().map(|n| n.to_string()));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn rows(x: &[f64]) -> Vec<RecordRow> {
        x.iter()
            .enumerate()
            .map(|(i, &v)| RecordRow {
                step_index: i as u64 + 1,
                sim_time_ns: (i as u64 + 1) * 1_000_000,
                cmd: vec![],
                y: vec![v],
            })
            .collect()
    }

    #[test]
    fn peak_rms_and_upcrossings() {
        let ex = Exceedance { default_fractions: vec![0.5], levels: BTreeMap::from([("b".to_string(), vec![1.0])]) };
        let c = Columns::new(&["a".into()], &ex, "s.toml");
        assert!(c.unwrap_err().to_string().starts_with("s.toml: exceedance.levels.b: the plant has no output 'b'"));
        let ex = Exceedance { default_fractions: vec![0.5], levels: BTreeMap::new() };
        let c = Columns::new(&["a".into()], &ex, "s.toml").unwrap();
        assert_eq!(c.names(), ["a_peak", "a_t_peak_s", "a_rms", "a_exc_0.5pk"]);
        // |x| crosses 2 (half the peak 4) upwards at rows 2, 4 and 6; a value equal to the level
        // is not above it.
        let cells = c.cells(&rows(&[0.0, 3.0, 1.0, -4.0, 2.0, -2.5, 0.0]));
        assert_eq!(cells, ["4.0", "0.004", &format!("{:?}", (36.25f64 / 7.0).sqrt()), "3"]);
    }
}
