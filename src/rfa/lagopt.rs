//! Optional lag-root optimisation: an outer nonlinear search over ln γ around the linear fits
//! (variable projection: for fixed γ, every other coefficient is the exact linear least-squares
//! solution, so the objective is a function of γ alone).
//!
//! The search is a plain Nelder–Mead simplex on x = ln γ (no derivatives, no extra crate), with
//! x clamped to [ln(k_min/10), ln(10·k_max)] (k_min, k_max = smallest and largest fitted k > 0) so that roots stay
//! in the range the data can resolve. The objective is the fit's own weighted normalised rms
//! over the fitted points, sqrt(Σ W_ij² w_k² |Q_fit − Q|² / count). For minimum-state fits each
//! evaluation is a full alternating fit, warm-started from the best D found so far; that makes
//! the objective slightly path dependent, and it is expensive (use a release build).

use super::table::Prep;
use super::{fit, FitMethod, FitOptions, FitReport, GafTable, LagRule, MinStateStart, Rfa, RfaError};
use nalgebra::Complex;
use serde::Serialize;

/// Settings of [`fit_optimised_lags`].
#[derive(Debug, Clone, PartialEq)]
pub struct LagOptimisation {
    /// Maximum number of objective evaluations (fits).
    pub max_evals: usize,
    /// Initial simplex step in ln γ.
    pub initial_step: f64,
    /// Stop when the simplex's objective values agree to this relative spread.
    pub tol: f64,
    /// Smallest allowed ratio between two roots (points closer are rejected), keeping the lag
    /// terms distinguishable; without it the search likes to cluster roots, buying a little
    /// error with large cancelling lag matrices. Relaxed to the starting set's own smallest
    /// ratio if that is smaller. 1 disables it.
    pub min_ratio: f64,
}

impl Default for LagOptimisation {
    fn default() -> Self {
        LagOptimisation { max_evals: 400, initial_step: 0.3, tol: 1e-8, min_ratio: 1.2 }
    }
}

/// What the lag-root search did (attached to the returned [`FitReport`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LagOptimisationReport {
    pub initial_roots: Vec<f64>,
    pub initial_objective: f64,
    pub final_objective: f64,
    pub evaluations: usize,
    /// True if the simplex met `tol` before `max_evals`.
    pub converged: bool,
}

/// Weighted normalised rms of a fitted model over the fitted points (the objective of the fits).
fn objective(prep: &Prep, rfa: &Rfa) -> f64 {
    let (mut s, mut cnt) = (0.0, 0usize);
    for (p, &idx) in prep.pos.iter().enumerate() {
        // Q(ik) once per point (the same values `eval_element` gives element by element).
        let q = rfa.eval(Complex::new(0.0, prep.kp[p]));
        let w = prep.wp[p];
        for i in 0..prep.m {
            for j in 0..prep.n {
                let wij = prep.fitw[(i, j)];
                if wij == 0.0 {
                    continue;
                }
                // |d|² directly (no hypot and square: the same value to rounding)
                let d2 = (q[(i, j)] - prep.table.q[idx][(i, j)]).norm_sqr();
                let wij = if prep.pointw.is_some() { prep.point_weight(p, i, j) } else { wij };
                let ww = wij * w;
                s += ww * ww * d2;
                cnt += 1;
            }
        }
    }
    if cnt == 0 {
        0.0
    } else {
        (s / cnt as f64).sqrt()
    }
}

/// Fit with lag roots optimised by Nelder–Mead on ln γ, starting from `opts.lags`. Returns the
/// model and report of the best roots found (`FitReport::lag_optimisation` says how it went).
pub fn fit_optimised_lags(
    table: &GafTable,
    opts: &FitOptions,
    lo: &LagOptimisation,
) -> Result<(Rfa, FitReport), RfaError> {
    // Validates everything once and gives the starting roots.
    let prep0 = Prep::new(table, opts)?;
    let g0 = prep0.gamma.clone();
    let nl = g0.len();
    if nl == 0 || lo.max_evals == 0 {
        return fit(table, opts);
    }
    if !(lo.initial_step.is_finite()
        && lo.initial_step > 0.0
        && lo.tol.is_finite()
        && lo.tol >= 0.0
        && lo.min_ratio.is_finite()
        && lo.min_ratio >= 1.0)
    {
        return Err(RfaError::InvalidOption {
            name: "lag optimisation",
            message: format!(
                "initial_step = {} must be > 0, tol = {} >= 0, min_ratio = {} >= 1",
                lo.initial_step, lo.tol, lo.min_ratio
            ),
        });
    }
    let min_sep = {
        let mut x: Vec<f64> = g0.iter().map(|g| g.ln()).collect();
        x.sort_by(f64::total_cmp);
        let start_sep = x.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
        lo.min_ratio.ln().min(start_sep)
    };
    // Bounds from the fitted points (k with weight 0 are outside the fit's range).
    let kmin = prep0.kp.iter().copied().fold(f64::INFINITY, f64::min);
    let kmax = prep0.kp.iter().copied().fold(0.0f64, f64::max);
    let (xlo, xhi) = ((kmin / 10.0).ln(), (10.0 * kmax).ln());
    let mut best_d: Option<nalgebra::DMatrix<f64>> = None;
    let mut best_f = f64::INFINITY;
    let mut best_x: Vec<f64> = Vec::new();
    let evals = std::cell::Cell::new(0usize);
    let mut eval = |x: &[f64]| -> f64 {
        evals.set(evals.get() + 1);
        let mut xs: Vec<f64> = x.iter().map(|v| v.clamp(xlo, xhi)).collect();
        xs.sort_by(f64::total_cmp);
        if xs.windows(2).any(|w| w[1] - w[0] < min_sep * (1.0 - 1e-12)) {
            return f64::INFINITY;
        }
        let g: Vec<f64> = x.iter().map(|v| v.clamp(xlo, xhi).exp()).collect();
        let mut o = opts.clone();
        o.lags = LagRule::List(g);
        if let (FitMethod::MinimumState { .. }, Some(d)) = (&o.method, &best_d) {
            o.min_state_start = MinStateStart::D(d.clone());
        }
        let Ok(prep) = prep0.with_lags(&o) else {
            return f64::INFINITY; // duplicate roots after clamping
        };
        let rfa = match &o.method {
            FitMethod::Roger => super::roger::fit(&prep).0,
            FitMethod::MinimumState { max_iter, tol, .. } => super::minstate::fit(&prep, *max_iter, *tol).rfa,
        };
        let f = objective(&prep, &rfa);
        if f < best_f {
            best_f = f;
            best_x = x.iter().map(|v| v.clamp(xlo, xhi)).collect();
            if matches!(o.method, FitMethod::MinimumState { .. }) {
                best_d = Some(rfa.d.clone());
            }
        }
        f
    };

    // Nelder–Mead (reflection 1, expansion 2, contraction 1/2, shrink 1/2).
    let x0: Vec<f64> = g0.iter().map(|g| g.ln()).collect();
    let mut simplex: Vec<Vec<f64>> = vec![x0.clone()];
    for i in 0..nl {
        let mut x = x0.clone();
        x[i] += lo.initial_step;
        simplex.push(x);
    }
    let mut fv: Vec<f64> = simplex.iter().map(|x| eval(x)).collect();
    let f_initial = fv[0];
    let mut converged = false;
    while evals.get() < lo.max_evals {
        let mut order: Vec<usize> = (0..=nl).collect();
        order.sort_by(|&a, &b| fv[a].total_cmp(&fv[b]));
        simplex = order.iter().map(|&i| simplex[i].clone()).collect();
        fv = order.iter().map(|&i| fv[i]).collect();
        let (fb, fw) = (fv[0], fv[nl]);
        if (fw - fb).abs() <= lo.tol * fb.abs().max(f64::MIN_POSITIVE) {
            converged = true;
            break;
        }
        let centroid: Vec<f64> = (0..nl).map(|d| simplex[..nl].iter().map(|x| x[d]).sum::<f64>() / nl as f64).collect();
        let along =
            |t: f64| -> Vec<f64> { (0..nl).map(|d| centroid[d] + t * (simplex[nl][d] - centroid[d])).collect() };
        let xr = along(-1.0);
        let fr = eval(&xr);
        if fr < fv[0] {
            let xe = along(-2.0);
            let fe = eval(&xe);
            if fe < fr {
                simplex[nl] = xe;
                fv[nl] = fe;
            } else {
                simplex[nl] = xr;
                fv[nl] = fr;
            }
        } else if fr < fv[nl - 1] {
            simplex[nl] = xr;
            fv[nl] = fr;
        } else {
            let (xc, fc) = if fr < fv[nl] {
                let xc = along(-0.5);
                let fc = eval(&xc);
                (xc, fc)
            } else {
                let xc = along(0.5);
                let fc = eval(&xc);
                (xc, fc)
            };
            if fc < fv[nl].min(fr) {
                simplex[nl] = xc;
                fv[nl] = fc;
            } else {
                for i in 1..=nl {
                    let xs: Vec<f64> = (0..nl).map(|d| simplex[0][d] + 0.5 * (simplex[i][d] - simplex[0][d])).collect();
                    fv[i] = eval(&xs);
                    simplex[i] = xs;
                }
            }
        }
    }
    // Refit at the best roots seen (in their search order, so that a minimum-state warm start
    // from the D that produced the best value is consistent: it starts converged).
    let mut o = opts.clone();
    o.lags = LagRule::List(best_x.iter().map(|v| v.exp()).collect());
    if let (FitMethod::MinimumState { .. }, Some(d)) = (&o.method, &best_d) {
        o.min_state_start = MinStateStart::D(d.clone());
    }
    let (rfa, mut report) = fit(table, &o)?;
    let prep = Prep::new(table, &o)?;
    let f_final = objective(&prep, &rfa);
    report.lag_optimisation = Some(LagOptimisationReport {
        initial_roots: g0,
        initial_objective: f_initial,
        final_objective: f_final,
        evaluations: evals.get(),
        converged,
    });
    if !converged {
        report
            .warnings
            .push(format!("lag-root search stopped at max_evals = {} before the simplex converged", lo.max_evals));
    }
    Ok((rfa, report))
}
