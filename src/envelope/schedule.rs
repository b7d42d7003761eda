//! A flight-condition schedule: a time table of V and altitude (or ρ), flown as straight
//! ramps between its rows (held before the first and after the last), read from CSV
//! (`t_s,V_m_s,altitude_m` or `t_s,V_m_s,rho_kg_m3`) or given inline in `plant.toml`'s
//! `[schedule]`.

use std::path::Path;

use serde::Deserialize;

use super::point::{check_altitude, Air, PointSpec};
use super::EnvelopeError;

/// How a schedule gives the air.
#[derive(Debug, Clone, PartialEq)]
pub enum ScheduleAir {
    AltitudeM(Vec<f64>),
    RhoKgM3(Vec<f64>),
    /// The case's density throughout.
    Case,
}

/// See the module doc.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    pub t_s: Vec<f64>,
    pub v_m_s: Vec<f64>,
    pub air: ScheduleAir,
}

/// `[schedule]` of `plant.toml`: either `file` or the columns inline.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSchedule {
    pub file: Option<String>,
    pub t_s: Option<Vec<f64>>,
    #[serde(rename = "V_m_s")]
    pub v_m_s: Option<Vec<f64>>,
    pub altitude_m: Option<Vec<f64>>,
    pub rho_kg_m3: Option<Vec<f64>>,
}

fn field(what: &str, message: String) -> EnvelopeError {
    EnvelopeError::Schedule(format!("{what}: {message}"))
}

impl Schedule {
    /// Checks the table: at least one row, equal column lengths, times finite and strictly
    /// increasing, V > 0, ρ > 0, altitudes inside the ISA. `what` names the source in errors.
    pub fn new(what: &str, t_s: Vec<f64>, v_m_s: Vec<f64>, air: ScheduleAir) -> Result<Self, EnvelopeError> {
        if t_s.is_empty() {
            return Err(field(what, "has no rows".into()));
        }
        let n = t_s.len();
        let air_len = match &air {
            ScheduleAir::AltitudeM(a) | ScheduleAir::RhoKgM3(a) => a.len(),
            ScheduleAir::Case => n,
        };
        if v_m_s.len() != n || air_len != n {
            return Err(field(
                what,
                format!("columns have different lengths (t_s {n}, V_m_s {}, air {air_len})", v_m_s.len()),
            ));
        }
        for i in 0..n {
            let row = i + 1;
            if !t_s[i].is_finite() {
                return Err(field(what, format!("row {row}: t_s = {} is not finite", t_s[i])));
            }
            if i > 0 && t_s[i] <= t_s[i - 1] {
                return Err(field(
                    what,
                    format!("row {row}: t_s = {} does not come after {} (times must increase)", t_s[i], t_s[i - 1]),
                ));
            }
            if !(v_m_s[i].is_finite() && v_m_s[i] > 0.0) {
                return Err(field(what, format!("row {row}: V_m_s = {} is not finite and > 0", v_m_s[i])));
            }
            match &air {
                ScheduleAir::AltitudeM(a) => {
                    check_altitude("altitude_m", a[i]).map_err(|e| field(what, format!("row {row}: {e}")))?;
                }
                ScheduleAir::RhoKgM3(r) if !(r[i].is_finite() && r[i] > 0.0) => {
                    return Err(field(what, format!("row {row}: rho_kg_m3 = {} is not finite and > 0", r[i])));
                }
                _ => {}
            }
        }
        Ok(Schedule { t_s, v_m_s, air })
    }

    /// Reads a CSV with a header row naming `t_s`, `V_m_s` and `altitude_m` or `rho_kg_m3`.
    pub fn from_csv(path: &Path) -> Result<Self, EnvelopeError> {
        let what = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| field(&what, format!("cannot read: {e}")))?;
        let mut lines =
            text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) =
            lines.next().ok_or_else(|| field(&what, "is empty (expected a header t_s,V_m_s,...)".into()))?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let col = |n: &str| names.iter().position(|x| *x == n);
        let t_col = col("t_s").ok_or_else(|| field(&what, format!("header has no t_s column ({header})")))?;
        let v_col = col("V_m_s").ok_or_else(|| field(&what, format!("header has no V_m_s column ({header})")))?;
        let (alt, rho) = (col("altitude_m"), col("rho_kg_m3"));
        if alt.is_some() && rho.is_some() {
            return Err(field(&what, "give altitude_m or rho_kg_m3, not both".into()));
        }
        let (mut t, mut v, mut a) = (Vec::new(), Vec::new(), Vec::new());
        for (ln, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let num = |c: usize, name: &str| -> Result<f64, EnvelopeError> {
                let s = cells.get(c).ok_or_else(|| field(&what, format!("line {}: no {name} value", ln + 1)))?;
                s.parse().map_err(|_| field(&what, format!("line {}: {name} = '{s}' is not a number", ln + 1)))
            };
            t.push(num(t_col, "t_s")?);
            v.push(num(v_col, "V_m_s")?);
            if let Some(c) = alt.or(rho) {
                a.push(num(c, if alt.is_some() { "altitude_m" } else { "rho_kg_m3" })?);
            }
        }
        let air = match (alt, rho) {
            (Some(_), _) => ScheduleAir::AltitudeM(a),
            (_, Some(_)) => ScheduleAir::RhoKgM3(a),
            _ => ScheduleAir::Case,
        };
        Schedule::new(&what, t, v, air)
    }

    /// From `plant.toml`'s `[schedule]` (`base` resolves a relative `file`).
    pub fn from_raw(raw: &RawSchedule, base: &Path) -> Result<Self, EnvelopeError> {
        if let Some(f) = &raw.file {
            if raw.t_s.is_some() || raw.v_m_s.is_some() || raw.altitude_m.is_some() || raw.rho_kg_m3.is_some() {
                return Err(field("[schedule]", "give file or the columns, not both".into()));
            }
            return Schedule::from_csv(&base.join(f));
        }
        let t = raw.t_s.clone().ok_or_else(|| field("[schedule]", "needs file or t_s".into()))?;
        let v = raw.v_m_s.clone().ok_or_else(|| field("[schedule]", "needs V_m_s".into()))?;
        let air = match (&raw.altitude_m, &raw.rho_kg_m3) {
            (Some(_), Some(_)) => return Err(field("[schedule]", "give altitude_m or rho_kg_m3, not both".into())),
            (Some(a), None) => ScheduleAir::AltitudeM(a.clone()),
            (None, Some(r)) => ScheduleAir::RhoKgM3(r.clone()),
            (None, None) => ScheduleAir::Case,
        };
        Schedule::new("[schedule]", t, v, air)
    }

    /// The point at time `t_s` (allocation-free).
    pub fn point_at(&self, t_s: f64) -> PointSpec {
        let n = self.t_s.len();
        let (i, w) = if t_s <= self.t_s[0] {
            (0, 0.0)
        } else if t_s >= self.t_s[n - 1] {
            (n - 1, 0.0)
        } else {
            let i = self.t_s.partition_point(|&x| x <= t_s) - 1;
            (i, (t_s - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i]))
        };
        let lerp = |c: &[f64]| if w == 0.0 { c[i] } else { c[i] + w * (c[i + 1] - c[i]) };
        PointSpec {
            v_m_s: lerp(&self.v_m_s),
            air: match &self.air {
                ScheduleAir::AltitudeM(a) => Air::AltitudeM(lerp(a)),
                ScheduleAir::RhoKgM3(r) => Air::RhoKgM3(lerp(r)),
                ScheduleAir::Case => Air::Case,
            },
        }
    }

    /// Time of the last row, s.
    pub fn end_s(&self) -> f64 {
        self.t_s[self.t_s.len() - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramps_between_rows_and_holds_outside() {
        let s =
            Schedule::new("t", vec![1.0, 3.0], vec![45.0, 60.0], ScheduleAir::AltitudeM(vec![0.0, 1000.0])).unwrap();
        assert_eq!(s.point_at(0.0), PointSpec { v_m_s: 45.0, air: Air::AltitudeM(0.0) });
        assert_eq!(s.point_at(2.0), PointSpec { v_m_s: 52.5, air: Air::AltitudeM(500.0) });
        assert_eq!(s.point_at(9.0), PointSpec { v_m_s: 60.0, air: Air::AltitudeM(1000.0) });
    }

    #[test]
    fn bad_tables_are_one_line_naming_the_row() {
        let e = |t: Vec<f64>, v: Vec<f64>, a: ScheduleAir| Schedule::new("s.csv", t, v, a).unwrap_err().to_string();
        assert_eq!(
            e(vec![0.0, 2.0, 1.0], vec![50.0; 3], ScheduleAir::Case),
            "schedule: s.csv: row 3: t_s = 1 does not come after 2 (times must increase)"
        );
        assert_eq!(
            e(vec![0.0], vec![-1.0], ScheduleAir::Case),
            "schedule: s.csv: row 1: V_m_s = -1 is not finite and > 0"
        );
        assert_eq!(
            e(vec![0.0], vec![50.0], ScheduleAir::RhoKgM3(vec![0.0])),
            "schedule: s.csv: row 1: rho_kg_m3 = 0 is not finite and > 0"
        );
        assert_eq!(
            e(vec![0.0], vec![50.0], ScheduleAir::AltitudeM(vec![21000.0])),
            "schedule: s.csv: row 1: altitude_m: 21000 m is outside the ISA's range 0 to 20000 m"
        );
        assert_eq!(e(vec![], vec![], ScheduleAir::Case), "schedule: s.csv: has no rows");
    }
}
