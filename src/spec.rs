//! The model specification and the one pipeline from a case directory to an assembled model.
//!
//! Raw modelling options ([`ModelOptions`]: every field optional, as a user, a plant config or
//! the CLI give them) are validated once into a [`ModelSpec`] with every default filled in; the
//! defaults live here and nowhere else (the CLI's flags have none of their own, the daemon
//! builds its bundled model from `ModelOptions` too). [`build`] then runs the whole path of the
//! paper for a case: load (OP4, TOML), select modes, fit the RFA of Eq. 3 (by default with the
//! physics-chosen range, weights and lags of [`crate::rfa::policy`]), substitute the derivatives
//! (Sec. IV), assemble the scenario of Table 1, and check the result against the tabulated
//! equation it came from ([`crate::analysis::gate`]). [`artifact`] turns a build into the file
//! the plant loads, with the fit's choices and the gate's figures in its provenance.

use std::path::Path;

use thiserror::Error;

use crate::analysis::gate::{self, GateReport, GateSettings};
use crate::artifact::{ModelArtifact, Provenance};
use crate::envelope::{AtPoint, MachAero, ModelFamily, PointSpec};
use crate::model::Case;
use crate::rfa::policy::{KWeights, PhysicsFit};
use crate::rfa::{FitMethod, FitOptions, LagRule};
use crate::unified::aeroelastic::{self, AssemblyOptions, AssemblyResult, CaseMatrices, ElasticSelection, Prepared};
use crate::unified::{self, Scenario};

/// Default number of Roger lag roots when the count is fixed but not the roots
/// (`--lag-rule zaero|roger` without `--lags`).
pub const DEFAULT_ROGER_LAGS: usize = 4;
/// Default number of minimum-state lag states.
pub const DEFAULT_MIN_STATE_STATES: usize = 8;

/// A bad option: names it, says why.
#[derive(Debug, Error)]
pub enum SpecError {
    #[error("{name}: {message}")]
    Option { name: &'static str, message: String },
    #[error(transparent)]
    Case(#[from] crate::io::case::CaseError),
    #[error(transparent)]
    Pipeline(#[from] aeroelastic::PipelineError),
    #[error(transparent)]
    Assembly(#[from] unified::AssemblyError),
    #[error(transparent)]
    Gate(#[from] gate::GateError),
    #[error(transparent)]
    Envelope(#[from] crate::envelope::EnvelopeError),
}

fn bad(name: &'static str, message: String) -> SpecError {
    SpecError::Option { name, message }
}

/// Raw modelling options; `None`/`false` means "the default". Names follow the CLI flags.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelOptions {
    /// flight-dynamics | full-frequency | quasi-steady-aeroelastic | aeroelastic.
    pub scenario: Option<String>,
    /// A count (first N), comma-separated names, or `all`.
    pub elastic: Option<String>,
    /// roger | minimum-state.
    pub fit: Option<String>,
    /// Number of Roger lag roots or minimum-state lag states.
    pub lags: Option<usize>,
    /// zaero | roger | a comma-separated list of γ: fixes the roots (then not optimised
    /// unless `optimise_lags` says so).
    pub lag_rule: Option<String>,
    /// Optimise the lag roots (default: yes when they are placed automatically, no for a given rule).
    pub optimise_lags: Option<bool>,
    /// Fit only the tabulated k ≤ this.
    pub fit_k_max: Option<f64>,
    /// Per-k weights 1/max(k, K0) instead of the relative weights.
    pub fit_low_k_weight: Option<f64>,
    /// Uniform per-k weights.
    pub fit_uniform_weights: bool,
    /// Margin on the physics range k = margin · ω_max · b / V_min.
    pub fit_k_margin: Option<f64>,
    /// Fit exactly the given options over the whole table (no physics-chosen range, weights or
    /// lags): the behaviour before the physics-chosen fit, for comparison.
    pub fit_manual: bool,
    /// Lowest airspeed of use (fit range and gate). Default: the case's V.
    pub v_min: Option<f64>,
    /// Highest airspeed of use (physical fit weights). Default: V_min.
    pub v_max: Option<f64>,
    /// Actuator bandwidth in Hz (the fit range covers it).
    pub actuator_bandwidth_hz: Option<f64>,
    pub no_double_matching: bool,
    pub no_slope_constraint: bool,
    pub no_invariance: bool,
    pub no_a2: bool,
    /// Mach set label (e.g. `aero.mach_0`); default the primary `[aero]` table.
    pub mach_set: Option<String>,
    /// Refuse a model whose gate figures exceed the thresholds.
    pub strict: bool,
    /// Assemble at this flight condition (`V=<m/s>[,altitude=<m>|,rho=<kg/m3>]`) instead of the
    /// case's, on the case's fit.
    pub at: Option<String>,
}

/// Validated options with every default filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// The scenario asked for, or `flight-dynamics`; use [`ModelSpec::scenario_for`] with a case.
    pub scenario: Scenario,
    /// Whether `--scenario` was given (else the case decides, see [`ModelSpec::scenario_for`]).
    pub scenario_given: bool,
    pub elastic: ElasticSelection,
    pub fit: FitOptions,
    /// None: `fit` exactly (manual).
    pub physics: Option<PhysicsFit>,
    pub slope_rigid_rows: bool,
    pub double_matching: bool,
    pub enforce_invariance: bool,
    pub mach_set: Option<String>,
    pub v_min: Option<f64>,
    pub v_max: Option<f64>,
    pub actuator_bandwidth_rad_s: Option<f64>,
    pub gate: GateSettings,
    /// The flight condition to assemble at (None: the case's).
    pub at: Option<PointSpec>,
}

pub fn parse_scenario(s: &str) -> Result<Scenario, SpecError> {
    Scenario::parse(s).ok_or_else(|| {
        bad(
            "--scenario",
            format!("unknown scenario '{s}' (expected one of: flight-dynamics, full-frequency, quasi-steady-aeroelastic, aeroelastic)"),
        )
    })
}

fn positive(name: &'static str, v: Option<f64>) -> Result<Option<f64>, SpecError> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(bad(name, format!("{x} is not finite and > 0"))),
        other => Ok(other),
    }
}

impl ModelOptions {
    /// Options with a scenario (and everything else default).
    pub fn scenario(s: &str) -> Self {
        ModelOptions { scenario: Some(s.to_string()), ..Default::default() }
    }

    /// Validate and fill in the defaults.
    pub fn validate(&self) -> Result<ModelSpec, SpecError> {
        let scenario = parse_scenario(self.scenario.as_deref().unwrap_or("flight-dynamics"))?;
        let elastic = match self.elastic.as_deref().map(str::trim) {
            None | Some("all") => ElasticSelection::All,
            Some(s) => match s.parse::<usize>() {
                Ok(n) => ElasticSelection::FirstN(n),
                Err(_) => {
                    let names: Vec<String> =
                        s.split(',').map(|x| x.trim().to_string()).filter(|x| !x.is_empty()).collect();
                    if names.is_empty() {
                        return Err(bad("--elastic", format!("'{s}' names no mode")));
                    }
                    ElasticSelection::Names(names)
                }
            },
        };
        let min_state = match self.fit.as_deref().unwrap_or("roger") {
            "roger" => false,
            "minimum-state" | "min-state" => true,
            other => return Err(bad("--fit", format!("unknown method '{other}' (expected roger or minimum-state)"))),
        };
        if self.lags == Some(0) && min_state {
            return Err(bad("--lags", "0: a minimum-state fit needs at least one lag state".into()));
        }
        let given_rule = match self.lag_rule.as_deref() {
            None => None,
            Some(rule) => {
                let n = self.lags.unwrap_or(if min_state { DEFAULT_MIN_STATE_STATES } else { DEFAULT_ROGER_LAGS });
                Some(match rule {
                    "zaero" => LagRule::Zaero { n },
                    "roger" => LagRule::Roger { n },
                    list => LagRule::List(
                        list.split(',')
                            .map(|x| {
                                x.trim().parse::<f64>().map_err(|_| {
                                    bad("--lag-rule", format!("'{x}' is neither zaero, roger nor a number"))
                                })
                            })
                            .collect::<Result<_, _>>()?,
                    ),
                })
            }
        };
        let n_states = match &given_rule {
            Some(LagRule::List(l)) => l.len(),
            _ => self.lags.unwrap_or(if min_state { DEFAULT_MIN_STATE_STATES } else { DEFAULT_ROGER_LAGS }),
        };
        let mut fit = if min_state { FitOptions::minimum_state(n_states) } else { FitOptions::default() };
        if let FitMethod::MinimumState { n_states: ns, .. } = &mut fit.method {
            *ns = n_states;
        }
        if let Some(rule) = &given_rule {
            fit.lags = rule.clone();
        } else if !min_state {
            fit.lags = LagRule::Zaero { n: n_states };
        }
        fit.use_a2 = !self.no_a2;
        let k_max = positive("--fit-k-max", self.fit_k_max)?;
        let k0 = positive("--fit-low-k-weight", self.fit_low_k_weight)?;
        let margin = positive("--fit-k-margin", self.fit_k_margin)?;
        let v_min = positive("--v-min", self.v_min)?;
        let bw = positive("--actuator-bandwidth", self.actuator_bandwidth_hz)?;
        if k0.is_some() && self.fit_uniform_weights {
            return Err(bad("--fit-low-k-weight", "conflicts with --fit-uniform-weights".into()));
        }
        let physics = if self.fit_manual {
            if k_max.is_some() || k0.is_some() || margin.is_some() || self.fit_uniform_weights {
                return Err(bad(
                    "--fit-manual",
                    "fits the whole table with unit weights; it conflicts with --fit-k-max, --fit-k-margin and the weight options".into(),
                ));
            }
            None
        } else {
            Some(PhysicsFit {
                k_margin: margin.unwrap_or(crate::rfa::policy::DEFAULT_K_MARGIN),
                k_max,
                weights: match (k0, self.fit_uniform_weights) {
                    (Some(k0), _) => KWeights::LowK(k0),
                    (None, true) => KWeights::Uniform,
                    (None, false) => KWeights::Physical,
                },
                lags: given_rule.clone(),
                n_lags: if min_state { None } else { self.lags },
                optimise: self.optimise_lags.unwrap_or(given_rule.is_none()),
            })
        };
        Ok(ModelSpec {
            scenario,
            scenario_given: self.scenario.is_some(),
            elastic,
            fit,
            physics,
            slope_rigid_rows: !self.no_slope_constraint,
            double_matching: !self.no_double_matching,
            enforce_invariance: !self.no_invariance,
            mach_set: self.mach_set.clone(),
            v_min,
            v_max: positive("--v-max", self.v_max)?,
            actuator_bandwidth_rad_s: bw.map(|hz| 2.0 * std::f64::consts::PI * hz),
            gate: GateSettings { strict: self.strict, ..GateSettings::default() },
            at: match self.at.as_deref() {
                None => None,
                Some(a) => Some(PointSpec::parse(a).map_err(|e| bad("--at", e.to_string()))?),
            },
        })
    }
}

pub use crate::io::case::Loaded;

/// The complete case ([`crate::io::case::load`]).
pub fn load(dir: &Path) -> Result<Loaded, SpecError> {
    Ok(crate::io::case::load(dir)?)
}

impl ModelSpec {
    /// The scenario for `case`: the one asked for; by default `flight-dynamics`, except for a case
    /// without rigid-body modes (a wind-tunnel typical section, a clamped wing), whose only
    /// meaningful model is the elastic one: `aeroelastic`.
    pub fn scenario_for(&self, case: &Case) -> Scenario {
        let elastic_only =
            !case.modes.is_empty() && case.modes.iter().all(|m| m.kind == crate::model::ModeKind::Elastic);
        if !self.scenario_given && elastic_only {
            Scenario::Aeroelastic
        } else {
            self.scenario
        }
    }

    /// The scenario for `case` and `purpose`: the one rule every command uses.
    pub fn scenario_for_purpose(&self, case: &Case, purpose: Purpose) -> Result<Scenario, SpecError> {
        match purpose {
            Purpose::Model => Ok(self.scenario_for(case)),
            Purpose::Flutter if !self.scenario_given => Ok(Scenario::Aeroelastic),
            Purpose::Flutter if self.scenario == Scenario::FlightDynamics => Err(bad(
                "--scenario",
                "flight-dynamics (rigid body, quasi-steady) has nothing to flutter; flutter takes aeroelastic \
                 (the default), quasi-steady-aeroelastic or full-frequency"
                    .into(),
            )),
            Purpose::Flutter => Ok(self.scenario),
        }
    }

    /// Index of the Mach set in the case's tables.
    pub fn mach_index(&self, mats: &CaseMatrices) -> Result<usize, SpecError> {
        match &self.mach_set {
            None => Ok(0),
            Some(label) => mats.aero.iter().position(|m| &m.label == label).ok_or_else(|| {
                bad(
                    "--mach-set",
                    format!(
                        "no set '{label}' (have: {})",
                        mats.aero.iter().map(|m| m.label.as_str()).collect::<Vec<_>>().join(", ")
                    ),
                )
            }),
        }
    }

    /// The assembly options of this spec for `scenario` and `elastic` (which may differ from
    /// the spec's own, e.g. in a study).
    pub fn assembly_options(
        &self,
        mats: &CaseMatrices,
        scenario: Scenario,
        elastic: ElasticSelection,
    ) -> Result<AssemblyOptions, SpecError> {
        Ok(AssemblyOptions {
            scenario,
            elastic,
            fit: self.fit.clone(),
            slope_rigid_rows: self.slope_rigid_rows,
            double_matching: self.double_matching,
            mach_set: self.mach_index(mats)?,
            enforce_invariance: self.enforce_invariance,
            physics: self.physics.clone(),
            v_min: self.v_min,
            v_max: self.v_max,
            actuator_bandwidth_rad_s: self.actuator_bandwidth_rad_s,
        })
    }
}

/// An assembled model, with the fit that made it and the gate's verdict.
pub struct Built {
    pub result: AssemblyResult,
    /// The speed-independent part (None for a derivatives-only case).
    pub prepared: Option<Prepared>,
    pub gate: Option<GateReport>,
    /// The model at any condition of the envelope, on this fit.
    pub family: ModelFamily,
    /// The condition of `--at`, when given (the result is assembled there).
    pub at: Option<AtPoint>,
}

impl Built {
    /// The fit's choices and the gate's verdict, for stderr (one line each, plus the warnings).
    pub fn notes(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(p) = &self.result.physics {
            out.extend(p.to_text().lines().map(|l| format!("aeroplant: {l}")));
        }
        if let Some(g) = &self.result.gust_fit {
            out.push(format!(
                "aeroplant: gust columns ({}): fitted on the same lag roots, max error in range {:.3e}",
                g.axes.join(", "),
                g.max_k_error
            ));
        }
        if let Some(g) = &self.gate {
            out.push(format!("aeroplant: {}", g.summary()));
            for w in &g.warnings {
                out.push(format!("aeroplant: warning: {w}"));
            }
        }
        if let Some(a) = &self.at {
            let c = &a.condition;
            out.push(format!(
                "aeroplant: at V = {} m/s, rho = {:.6} kg/m3{}, Mach {:.4}, q = {:.2} Pa: alpha0 = {:.4} deg, trim {}; tables {}",
                c.v_m_s,
                c.rho_kg_m3,
                c.altitude_m.map(|h| format!(" (ISA {h} m)")).unwrap_or_default(),
                c.mach,
                c.q_pa,
                a.trim.alpha0_rad.to_degrees(),
                self.family.trim.method,
                a.mach_tables
            ));
            for w in &a.warnings {
                out.push(format!("aeroplant: warning: {w}"));
            }
        }
        out
    }
}

/// What a model is built for: the scenario rule differs only in its default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// `assemble`, `analyze`, `fit`, `study`, `run`: see [`ModelSpec::scenario_for`].
    Model,
    /// `flutter`: needs elastic modes or lag states, so the default is `aeroelastic`, and an
    /// explicit `flight-dynamics` (rigid, quasi-steady: nothing that can flutter) is refused.
    Flutter,
}

/// Assemble `scenario`/`elastic` of a loaded case with the spec's fit options, at the case's
/// flight condition, and gate it (the gate runs when there is a fit).
pub fn build_with(
    l: &Loaded,
    spec: &ModelSpec,
    scenario: Scenario,
    elastic: ElasticSelection,
) -> Result<Built, SpecError> {
    match &l.matrices {
        None => {
            if scenario != Scenario::FlightDynamics {
                return Err(bad(
                    "--scenario",
                    format!(
                        "case '{}': scenario '{}' needs [structure] and [aero] tables; a derivatives-only case has only flight-dynamics",
                        l.case.name,
                        scenario.name()
                    ),
                ));
            }
            let assembled = unified::assemble_flight_dynamics(&l.case)?;
            let structure = unified::rigid_structure(&l.case).expect("flight dynamics had mass");
            let mut aero = unified::AeroMatrices::zeros(6, l.case.surfaces.len());
            if let (Some(d), Some(m)) = (&l.case.derivatives, &l.case.mass) {
                aero.substitute_rigid(&unified::derivatives::rigid_aero(d, &l.case.flight, &l.case.reference, m));
            }
            let zero = unified::AeroMatrices::zeros(6, l.case.surfaces.len());
            let parts = aeroelastic::Parts {
                scenario,
                mode_idx: &[0, 1, 2, 3, 4, 5],
                structure: &structure,
                aero_fit: &zero,
                enforce_invariance: false,
            };
            let tables = vec![MachAero { label: "derivatives".into(), mach: l.case.flight.mach, aero: zero.clone() }];
            let v = l.case.flight.v;
            let family = ModelFamily::new(&l.case, parts, tables, spec.v_min.unwrap_or(v).min(v), v)?;
            let result = AssemblyResult {
                assembled,
                mode_idx: (0..6).collect(),
                structure,
                aero,
                rfa: None,
                report: None,
                double_matching_max_correction: None,
                invariance_max_correction: None,
                physics: None,
                gust_fit: None,
            };
            at_point(Built { result, prepared: None, gate: None, family, at: None }, l, spec)
        }
        Some(mats) => {
            let (prep, report) = fit_gated(l, mats, spec, scenario, elastic)?;
            let result = aeroelastic::finish(&l.case, &prep, &l.case.flight)?;
            let family = family_of(l, mats, spec, &prep)?;
            at_point(Built { result, prepared: Some(prep), gate: Some(report), family, at: None }, l, spec)
        }
    }
}

/// The family of a fitted model: the fit's matrices per Mach table (the spec's table as
/// fitted; every other table of the case on its lag states, see
/// [`aeroelastic::fit_other_mach`]), and the speeds the fit covers.
pub fn family_of(l: &Loaded, mats: &CaseMatrices, spec: &ModelSpec, prep: &Prepared) -> Result<ModelFamily, SpecError> {
    let v = l.case.flight.v;
    let primary = spec.mach_index(mats)?;
    let mut tables = Vec::with_capacity(mats.aero.len());
    for (i, t) in mats.aero.iter().enumerate() {
        let aero = if i == primary { prep.aero_fit.clone() } else { other_mach(l, mats, spec, prep, i)? };
        tables.push(MachAero { label: t.label.clone(), mach: t.mach, aero });
    }
    let v_min = spec.v_min.unwrap_or(v).min(v);
    Ok(ModelFamily::new(&l.case, prep.parts(), tables, v_min, spec.v_max.unwrap_or(v).max(v))?)
}

/// Another Mach table's fitted aerodynamics on the lag roots of `prep`: a Roger fit is the
/// same fit (range, weights, slope constraints of the policy) with the roots pinned and not
/// optimised, so its D(pI − R)⁻¹E keeps E (stacked identities) and R; a minimum-state fit holds
/// D and R ([`aeroelastic::fit_other_mach`]).
fn other_mach(
    l: &Loaded,
    mats: &CaseMatrices,
    spec: &ModelSpec,
    prep: &Prepared,
    set: usize,
) -> Result<unified::AeroMatrices, SpecError> {
    if prep.rfa.method != "roger" || !prep.scenario.has_lags() {
        return Ok(aeroelastic::fit_other_mach(&l.case, mats, prep, set)?.0);
    }
    let names: Vec<String> = prep
        .mode_idx
        .iter()
        .filter(|&&i| l.case.modes[i].kind == crate::model::ModeKind::Elastic)
        .map(|&i| l.case.modes[i].name.clone())
        .collect();
    let elastic = if names.is_empty() { ElasticSelection::FirstN(0) } else { ElasticSelection::Names(names) };
    let mut opts = spec.assembly_options(mats, prep.scenario, elastic)?;
    opts.mach_set = set;
    if opts.v_max.is_none() {
        opts.v_max = Some(l.case.flight.v.max(spec.v_min.unwrap_or(0.0)));
    }
    let roots = prep.rfa.lag_roots();
    match &mut opts.physics {
        Some(p) => {
            p.lags = Some(LagRule::List(roots));
            p.n_lags = None;
            p.optimise = false;
        }
        None => opts.fit.lags = LagRule::List(roots),
    }
    let other = aeroelastic::prepare(&l.case, mats, &opts)?;
    if other.mode_idx != prep.mode_idx {
        return Err(bad("--mach-set", format!("Mach set {} selects other modes", mats.aero[set].label)));
    }
    Ok(other.aero_fit)
}

/// With `--at`: the model at that condition replaces the case's in `b.result`.
fn at_point(mut b: Built, l: &Loaded, spec: &ModelSpec) -> Result<Built, SpecError> {
    let Some(p) = &spec.at else { return Ok(b) };
    let cond = p.resolve(&l.case.flight)?;
    let at = b.family.at(&cond)?;
    b.result.assembled = at.assembled.clone();
    b.result.aero = at.aero.clone();
    b.result.invariance_max_correction = at.invariance_max_correction;
    b.at = Some(at);
    Ok(b)
}

/// The fit of `scenario`/`elastic` that [`build_with`] assembles (and `aeroplant fit`
/// reports): gated at the plant speeds from V_min (the spec's, else the case's V) to the case's
/// V, at the case's density.
pub fn fit_gated(
    l: &Loaded,
    mats: &CaseMatrices,
    spec: &ModelSpec,
    scenario: Scenario,
    elastic: ElasticSelection,
) -> Result<(Prepared, GateReport), SpecError> {
    let v = l.case.flight.v;
    let speeds = gate::plant_speeds(spec.v_min.unwrap_or(v).min(v), v);
    prepare_gated(l, mats, spec, scenario, elastic, &speeds, l.case.flight.rho)
}

/// Roger lag counts the gate chooses from when the count is not given.
pub const GATED_LAG_COUNTS: [usize; 5] = [2, 3, 4, 5, 6];

/// Fit (select modes, double-match, fit) and gate at `speeds`/`rho`. When the spec leaves the
/// Roger lag count open (the default), every count of [`GATED_LAG_COUNTS`] is fitted (range,
/// weights and optimised roots of [`crate::rfa::policy`]) and the one with the smallest gate
/// score (worse of root and crossing error against p-k on the table) is kept; a count within
/// 10 % of the best score with fewer lags wins the tie (fewer lag states for the plant). With
/// `strict`, a model above the gate's thresholds is refused.
pub fn prepare_gated(
    l: &Loaded,
    mats: &CaseMatrices,
    spec: &ModelSpec,
    scenario: Scenario,
    elastic: ElasticSelection,
    speeds: &[f64],
    rho: f64,
) -> Result<(Prepared, GateReport), SpecError> {
    let mut opts = spec.assembly_options(mats, scenario, elastic)?;
    if opts.v_max.is_none() {
        opts.v_max = speeds.iter().copied().reduce(f64::max);
    }
    let counts: Vec<Option<usize>> = match &opts.physics {
        Some(p)
            if p.lags.is_none()
                && p.n_lags.is_none()
                && matches!(opts.fit.method, FitMethod::Roger)
                && scenario.has_lags() =>
        {
            GATED_LAG_COUNTS.iter().map(|&n| Some(n)).collect()
        }
        _ => vec![None],
    };
    // Every count is fitted and gated on its own (on every core: each is the same computation
    // as alone, so the choice below is the same on any thread count); the choice runs in
    // count order. The largest counts take longest, so they are started first.
    let fit_one = |n: Option<usize>| -> Result<Prepared, aeroelastic::PipelineError> {
        let mut o = opts.clone();
        if let (Some(p), Some(n)) = (&mut o.physics, n) {
            p.n_lags = Some(n);
        }
        aeroelastic::prepare(&l.case, mats, &o)
    };
    let nc = counts.len();
    let mut fitted = crate::par::map_ordered(nc, None, &|i| fit_one(counts[nc - 1 - i]), &mut || {});
    fitted.reverse();
    let mut preps: Vec<Prepared> = Vec::with_capacity(nc);
    for (n, r) in counts.iter().zip(fitted) {
        match r {
            Ok(p) => preps.push(p),
            // A count the table cannot support (too few k) is skipped while others remain.
            Err(aeroelastic::PipelineError::Fit { err: crate::rfa::RfaError::Underdetermined { .. }, .. })
                if n.is_some() && nc > 1 => {}
            Err(e) => return Err(e.into()),
        }
    }
    let no_count = || bad("--lags", "no lag count could be fitted to the table".into());
    let refr = gate::reference(&l.case, preps.first().ok_or_else(no_count)?, speeds, rho)?;
    let reports = crate::par::map_ordered(
        preps.len(),
        None,
        &|i| gate::compare(&l.case, &preps[i], &refr, &spec.gate),
        &mut || {},
    );
    let mut best: Option<(Prepared, GateReport)> = None;
    let mut scored: Vec<crate::rfa::policy::LagCandidate> = Vec::new();
    for (prep, report) in preps.into_iter().zip(reports) {
        let report = report?;
        if let Some(c) = prep.physics.as_ref().and_then(|p| p.candidates.first()) {
            scored.push(crate::rfa::policy::LagCandidate { gate_score: Some(report.score()), ..c.clone() });
        }
        let better = match &best {
            None => true,
            Some((_, b)) => report.score() < 0.9 * b.score(),
        };
        if better {
            best = Some((prep, report));
        }
    }
    let (mut prep, report) = best.ok_or_else(no_count)?;
    if counts.len() > 1 {
        if let Some(p) = &mut prep.physics {
            p.chosen_n_lags = Some(prep.report.lag_roots.len());
            p.candidates = scored;
            p.lag_choice = "auto, count chosen by the fit gate".into();
        }
    }
    if spec.gate.strict && !report.passed {
        return Err(SpecError::Gate(gate::GateError::Refused(report.summary())));
    }
    Ok((prep, report))
}

/// [`build_with`] at the spec's own scenario and mode selection.
pub fn build(l: &Loaded, spec: &ModelSpec) -> Result<Built, SpecError> {
    build_with(l, spec, spec.scenario_for(&l.case), spec.elastic.clone())
}

/// The model artifact of a build (provenance: case, fit choices, gate figures).
pub fn artifact(case_dir: &Path, l: &Loaded, b: &Built) -> ModelArtifact {
    let res = &b.result;
    let asm = &res.assembled;
    let prov = Provenance {
        case: l.case.name.clone(),
        case_dir: case_dir.display().to_string(),
        case_hash: l.case.content_hash.clone(),
        scenario: asm.model.scenario.clone(),
        modes: asm.mode_names.clone(),
        n_lag_states: asm.n_lag,
        fit_method: res.report.as_ref().map(|r| r.method.clone()),
        lag_roots: res.report.as_ref().map(|r| r.lag_roots.clone()).unwrap_or_default(),
        fit_max_error: res.report.as_ref().map(|r| r.max_error),
        fit_choices: res.physics.clone(),
        gate: b.gate.clone(),
        gust_fit: res.gust_fit.clone(),
        generator: format!("aeroplant {}", env!("CARGO_PKG_VERSION")),
    };
    ModelArtifact::new(prov, asm.model.clone()).with_family(b.family.clone())
}
