//! `aeroplant analyze CASE_DIR [--scenario S] [--json]`: assemble, name the roots, recover the
//! classical 4×4 matrices and compare them with the independent closed form.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use nalgebra::DMatrix;
use serde_json::{json, Value};

use crate::analysis::{self, recover, Root, Weights};
use crate::cli::model_args::{self, ModelArgs};
use crate::closed_form;
use crate::unified::Scenario;

/// Everything `analyze` reports, as JSON.
pub fn analyze_json(case_dir: &Path, args: &ModelArgs) -> Result<Value> {
    let loaded = model_args::load(case_dir)?;
    let scenario = args.spec()?.scenario_for(&loaded.case);
    let built = model_args::assemble(&loaded, args)?;
    let res = &built.result;
    let case = &loaded.case;
    let asm = &res.assembled;
    let roots = analysis::named_roots(asm)?;
    let check = crate::analysis::zero_roots::check_rigid_roots(&res.assembled, &roots);
    let mut out = json!({
        "case": case.name,
        "case_dir": case_dir.display().to_string(),
        "content_hash": case.content_hash,
        "scenario": scenario.name(),
        "n_states": asm.model.n_states(),
        "surfaces": case.surfaces,
        "modes": asm.mode_names,
        "n_lag_states": asm.n_lag,
        "eigenvalues": roots,
        "rigid_root_check": check,
    });
    if let Some(r) = &res.report {
        out["fit"] = json!({"method": r.method, "lag_roots": r.lag_roots, "max_error": r.max_error, "rms_error": r.rms_error, "warnings": r.warnings});
    }
    if let Some(p) = &res.physics {
        out["fit_choices"] = serde_json::to_value(p)?;
    }
    if let Some(g) = &built.gate {
        out["gate"] = serde_json::to_value(g)?;
    }
    if let Some(x) = res.invariance_max_correction {
        out["invariance_max_relative_correction"] = json!(x);
    }
    if let Some(dm) = res.double_matching_max_correction {
        out["double_matching_max_correction"] = json!(dm);
    }
    if let Some(d) = &case.derivatives {
        out["absent_optional_derivatives"] = json!(d.absent_optional);
    }
    // The condition assembled at (the case's, or --at's with its trim): the closed form is
    // evaluated there too.
    let (flight, derivatives) = match &built.at {
        Some(a) => {
            out["flight_condition"] = json!({
                "V_m_s": a.condition.v_m_s,
                "rho_kg_m3": a.condition.rho_kg_m3,
                "altitude_m": a.condition.altitude_m,
                "mach": a.condition.mach,
                "q_pa": a.condition.q_pa,
                "trim": a.trim,
                "trim_method": built.family.trim.method,
                "mach_tables": a.mach_tables,
                "warnings": a.warnings,
            });
            (a.flight.clone(), a.trim.derivatives(built.family.case.derivatives.as_ref()))
        }
        None => (case.flight.clone(), case.derivatives.clone()),
    };
    let fd = scenario == Scenario::FlightDynamics;
    if let (true, Some(mut rec), Some(d), Some(m)) = (fd, recover::recover(asm), &derivatives, &case.mass) {
        // The classical equations have the surfaces (and the engine's throttle) as inputs: keep
        // those channels of [v, v̇, v̈] (the gust channels, when the model has them, follow them
        // in each).
        let (nc, nch) = (case.channels().len(), asm.model.n_channels());
        let sel: Vec<usize> = (0..3).flat_map(|q| (0..nc).map(move |j| q * nch + j)).collect();
        rec.b_long = rec.b_long.select_columns(&sel);
        rec.b_lat = rec.b_lat.select_columns(&sel);
        let model_inputs: Vec<&crate::statespace::Signal> = sel.iter().map(|&i| &asm.model.inputs[i]).collect();
        let long = closed_form::longitudinal(d, &flight, &case.reference, m);
        let lat = closed_form::lateral(d, &flight, &case.reference, m);
        let (long, lat) = match &case.thrust {
            Some(t) => closed_form::with_engine(long, lat, t, d, &flight, &case.reference, m),
            None => (long, lat),
        };
        // Control-surface inertia (MHC) adds δ̈ columns that a derivatives model cannot have;
        // the identity is then checked on the δ and δ̇ columns only.
        let has_mc = res.structure.m_c.iter().any(|&x| x != 0.0);
        let ncols = if has_mc { 2 * nc } else { 3 * nc };
        let cmp = recover::compare_columns(&rec, &long, &lat, ncols);
        out["closed_form_compared_inputs"] =
            json!(model_inputs[..ncols].iter().map(|s| s.name.clone()).collect::<Vec<_>>());
        let w = analysis::weights(asm);
        let inputs: Vec<&str> = model_inputs.iter().map(|s| s.name.as_str()).collect();
        let plane =
            |states: &[&str; 4], a: &DMatrix<f64>, b: &DMatrix<f64>, cf: &closed_form::Classical| -> Result<Value> {
                Ok(json!({
                    "states": states,
                    "inputs": inputs,
                    "A": rows(a),
                    "B": rows(b),
                    "closed_form": {"A": rows(&cf.a), "B": rows(&cf.b)},
                    "roots": analysis::named_roots_classical(a, states, &w)?,
                    "closed_form_roots": analysis::named_roots_classical(&cf.a, states, &w)?,
                }))
            };
        out["longitudinal"] = plane(&long.states, &rec.a_long, &rec.b_long, &long)?;
        out["lateral"] = plane(&lat.states, &rec.a_lat, &rec.b_lat, &lat)?;
        out["closed_form_max_rel_diff"] = json!(cmp.max);
        out["closed_form_comparison"] = serde_json::to_value(&cmp)?;
    }
    Ok(out)
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

fn fmt_eig(r: &Root) -> String {
    if r.im == 0.0 {
        format!("{:>11.5}", r.re)
    } else {
        format!("{:>11.5} {} {:>9.5}i", r.re, if r.im < 0.0 { '-' } else { '+' }, r.im.abs())
    }
}

fn fmt_opt(x: Option<f64>, prec: usize) -> String {
    x.map(|v| format!("{v:.prec$}")).unwrap_or_else(|| "-".into())
}

/// The human-readable report: a table like the paper's Table 2.
pub fn analyze_text(v: &Value) -> Result<String> {
    let roots: Vec<Root> = serde_json::from_value::<Vec<RootIn>>(v["eigenvalues"].clone())
        .context("internal: eigenvalues")?
        .into_iter()
        .map(Root::from)
        .collect();
    let mut cf: Vec<Root> = Vec::new();
    for plane in ["longitudinal", "lateral"] {
        if let Ok(r) = serde_json::from_value::<Vec<RootIn>>(v[plane]["closed_form_roots"].clone()) {
            cf.extend(r.into_iter().map(Root::from));
        }
    }
    let mut s = String::new();
    writeln!(
        s,
        "case {}  scenario {}  states {}  lag states {}",
        v["case"].as_str().unwrap_or("?"),
        v["scenario"].as_str().unwrap_or("?"),
        v["n_states"],
        v["n_lag_states"]
    )?;
    if let Some(f) = v.get("flight_condition") {
        let num = |k: &str| f[k].as_f64().unwrap_or(f64::NAN);
        writeln!(
            s,
            "at V = {} m/s, rho = {:.6} kg/m3{}, Mach {:.4}, q = {:.2} Pa; trim alpha0 = {:.4} deg, theta0 = {:.4} deg, deflections {} rad ({}); tables {}",
            num("V_m_s"),
            num("rho_kg_m3"),
            f["altitude_m"].as_f64().map(|h| format!(" (ISA {h} m)")).unwrap_or_default(),
            num("mach"),
            num("q_pa"),
            f["trim"]["alpha0_rad"].as_f64().unwrap_or(f64::NAN).to_degrees(),
            f["trim"]["theta0_rad"].as_f64().unwrap_or(f64::NAN).to_degrees(),
            f["trim"]["delta_rad"],
            f["trim_method"].as_str().unwrap_or("?"),
            f["mach_tables"].as_str().unwrap_or("?"),
        )?;
        for w in f["warnings"].as_array().into_iter().flatten() {
            writeln!(s, "warning: {}", w.as_str().unwrap_or("?"))?;
        }
    }
    if let Some(f) = v.get("fit") {
        writeln!(
            s,
            "RFA {}: lag roots {}, max element error {:.3e}, rms {:.3e}",
            f["method"].as_str().unwrap_or("?"),
            f["lag_roots"],
            f["max_error"].as_f64().unwrap_or(f64::NAN),
            f["rms_error"].as_f64().unwrap_or(f64::NAN)
        )?;
    }
    if let Ok(p) = serde_json::from_value::<crate::rfa::policy::PhysicsFitReport>(v["fit_choices"].clone()) {
        s += &p.to_text();
    }
    if let Ok(g) = serde_json::from_value::<crate::analysis::gate::GateReport>(v["gate"].clone()) {
        writeln!(s, "{}", g.summary())?;
        for w in &g.warnings {
            writeln!(s, "warning: {w}")?;
        }
    }
    let chk = &v["rigid_root_check"];
    let verdict = if chk["ok"].as_bool() == Some(true) { "" } else { "  ** CHECK FAILED **" };
    writeln!(
        s,
        "rigid-body zero roots: expected {}, found {}{verdict}",
        chk["expected_zero_roots"], chk["found_zero_roots"]
    )?;
    if let Some(sp) = chk["spurious_unstable"].as_array().filter(|a| !a.is_empty()) {
        writeln!(s, "spurious unstable rigid-body roots: {}", serde_json::to_string(sp)?)?;
    }
    writeln!(s)?;
    writeln!(
        s,
        "{:<16} {:>26} {:>9} {:>8}   {:>26} {:>9} {:>8}",
        "mode", "eigenvalue (assembled)", "wn", "zeta", "eigenvalue (closed form)", "wn", "zeta"
    )?;
    let mut used = vec![false; cf.len()];
    for r in roots.iter().filter(|r| r.im >= 0.0) {
        let m = cf.iter().enumerate().position(|(i, c)| !used[i] && c.mode == r.mode && c.im >= 0.0);
        let (ce, cw, cz) = match m {
            Some(i) => {
                used[i] = true;
                (fmt_eig(&cf[i]), format!("{:.5}", cf[i].wn), fmt_opt(cf[i].zeta, 5))
            }
            None => ("-".into(), "-".into(), "-".into()),
        };
        writeln!(
            s,
            "{:<16} {:>26} {:>9.5} {:>8}   {:>26} {:>9} {:>8}",
            r.mode,
            fmt_eig(r),
            r.wn,
            fmt_opt(r.zeta, 5),
            ce,
            cw,
            cz
        )?;
    }
    if let Some(d) = v["closed_form_max_rel_diff"].as_f64() {
        writeln!(s)?;
        writeln!(s, "closed-form identity (T_A^-1 A T_A vs classical A, B): max relative difference {d:.3e}")?;
    }
    if let Some(a) = v["absent_optional_derivatives"].as_array() {
        if !a.is_empty() {
            let names: Vec<&str> = a.iter().filter_map(|x| x.as_str()).collect();
            writeln!(s, "optional derivatives absent (taken as 0): {}", names.join(", "))?;
        }
    }
    Ok(s)
}

#[derive(serde::Deserialize)]
struct RootIn {
    re: f64,
    im: f64,
    mode: String,
}

impl From<RootIn> for Root {
    fn from(r: RootIn) -> Root {
        Root::new(nalgebra::Complex::new(r.re, r.im), r.mode)
    }
}

/// Weights for naming classical roots of a case (rigid mass/inertia, speed).
pub fn case_weights(v: f64, m: &crate::model::MassProps) -> Weights {
    Weights { v, m: m.m, ixx: m.ixx, iyy: m.iyy, izz: m.izz }
}
