//! The modelling flags shared by `analyze`, `assemble`, `fit`, `study` and `flutter`: clap's
//! view of [`crate::spec::ModelOptions`]. The flags have no clap defaults (each is an `Option`
//! or a switch, so "not given" reaches [`ModelOptions::validate`], which fills the defaults in:
//! they exist once, in [`crate::spec`] and [`crate::rfa::policy`]). The help strings restate
//! those defaults for the user; `tests/it/docs.rs` checks them against `validate` and the
//! constants.

use std::path::Path;

use anyhow::Result;
use clap::Args;

pub use crate::spec::Loaded;
use crate::spec::{self, Built, ModelOptions, ModelSpec};
use crate::unified::aeroelastic::ElasticSelection;
use crate::unified::Scenario;

#[derive(Debug, Clone, Args, Default)]
pub struct ModelArgs {
    /// flight-dynamics | full-frequency | quasi-steady-aeroelastic | aeroelastic
    /// [default: flight-dynamics; flutter: aeroelastic]
    #[arg(long)]
    pub scenario: Option<String>,
    /// Elastic modes to keep: a count (first N) or comma-separated names. Default: all.
    #[arg(long)]
    pub elastic: Option<String>,
    /// RFA method: roger | minimum-state [default: roger]
    #[arg(long)]
    pub fit: Option<String>,
    /// Number of lag roots (Roger) or lag states (minimum-state), in the scenarios with lags
    /// (full-frequency, aeroelastic). Default: Roger 2–6, the count the fit gate picks (every
    /// command, `fit` included); 4 with --lag-rule zaero|roger or --fit-manual; minimum-state 8.
    #[arg(long)]
    pub lags: Option<usize>,
    /// Fix the lag roots: zaero | roger (rules on the fitted k_max), or a comma-separated list
    /// of γ. Default: placed over the fitted range and optimised.
    #[arg(long)]
    pub lag_rule: Option<String>,
    /// Do not optimise the lag roots.
    #[arg(long)]
    pub no_lag_optimisation: bool,
    /// Fit only the tabulated k <= K. Default: the physics range margin · ω_max · b / V_min.
    #[arg(long, value_name = "K")]
    pub fit_k_max: Option<f64>,
    /// Margin of the physics range [default: 1.5].
    #[arg(long)]
    pub fit_k_margin: Option<f64>,
    /// Weight the residuals at each k by 1/max(k, K0) instead of the relative weights.
    #[arg(long, value_name = "K0")]
    pub fit_low_k_weight: Option<f64>,
    /// Weight every k alike instead of the relative weights.
    #[arg(long)]
    pub fit_uniform_weights: bool,
    /// Fit the whole table with unit weights and the given (or ZAERO-rule) lags, as before the
    /// physics-chosen fit: for comparison only.
    #[arg(long)]
    pub fit_manual: bool,
    /// Lowest airspeed the model will be used at (fit range, gate). Default: the case's V
    /// (flutter: the lowest sweep speed).
    #[arg(long)]
    pub v_min: Option<f64>,
    /// Actuator bandwidth in Hz: the fit range covers it at V_min.
    #[arg(long, value_name = "HZ")]
    pub actuator_bandwidth: Option<f64>,
    /// Do not double-match the rigid-body entries of Q to the derivatives before the fit.
    #[arg(long)]
    pub no_double_matching: bool,
    /// Do not fix the rigid rows of A1 from Im Q/k at the smallest k (applied only when the rigid
    /// rows are not replaced by derivatives).
    #[arg(long)]
    pub no_slope_constraint: bool,
    /// Keep the panel data's rigid-body columns on the elastic rows as they are (do not impose
    /// position/heading invariance).
    #[arg(long)]
    pub no_invariance: bool,
    /// Fit without A2.
    #[arg(long)]
    pub no_a2: bool,
    /// Mach set label (e.g. `aero.mach_0`); default: the primary `[aero]` table.
    #[arg(long)]
    pub mach_set: Option<String>,
    /// Refuse the model when the fit gate's figures are above their thresholds.
    #[arg(long)]
    pub strict: bool,
    /// Assemble at this flight condition instead of the case's own, on the case's fit:
    /// V=<m/s>[,altitude=<m> (ISA ρ and Mach)|,rho=<kg/m3>]; the trim is recomputed from the
    /// derivatives (flutter: the sweep's density and Mach tables; fit: refused).
    #[arg(long, value_name = "V=..[,altitude=..|,rho=..]")]
    pub at: Option<String>,
}

impl ModelArgs {
    /// The raw options these flags say.
    pub fn options(&self) -> ModelOptions {
        ModelOptions {
            scenario: self.scenario.clone(),
            elastic: self.elastic.clone(),
            fit: self.fit.clone(),
            lags: self.lags,
            lag_rule: self.lag_rule.clone(),
            optimise_lags: if self.no_lag_optimisation { Some(false) } else { None },
            fit_k_max: self.fit_k_max,
            fit_low_k_weight: self.fit_low_k_weight,
            fit_uniform_weights: self.fit_uniform_weights,
            fit_k_margin: self.fit_k_margin,
            fit_manual: self.fit_manual,
            v_min: self.v_min,
            v_max: None,
            actuator_bandwidth_hz: self.actuator_bandwidth,
            no_double_matching: self.no_double_matching,
            no_slope_constraint: self.no_slope_constraint,
            no_invariance: self.no_invariance,
            no_a2: self.no_a2,
            mach_set: self.mach_set.clone(),
            strict: self.strict,
            at: self.at.clone(),
        }
    }

    /// Validated settings.
    pub fn spec(&self) -> Result<ModelSpec> {
        Ok(self.options().validate()?)
    }

    pub fn elastic(&self) -> Result<ElasticSelection> {
        Ok(self.spec()?.elastic)
    }
}

pub fn load(dir: &Path) -> Result<Loaded> {
    Ok(spec::load(dir)?)
}

/// Assemble `scenario`/`elastic` with the flags' fit options (and gate the result).
pub fn assemble_with(l: &Loaded, args: &ModelArgs, scenario: Scenario, elastic: ElasticSelection) -> Result<Built> {
    Ok(spec::build_with(l, &args.spec()?, scenario, elastic)?)
}

pub fn assemble(l: &Loaded, args: &ModelArgs) -> Result<Built> {
    let s = args.spec()?;
    Ok(spec::build(l, &s)?)
}

/// The fit's choices and the gate's verdict, for stderr ([`Built::notes`]).
pub fn fit_notes(b: &Built) -> Vec<String> {
    b.notes()
}
