//! Flutter and divergence sweeps: the RFA state space swept in speed or density, and an
//! independent p-k solution on the tabulated Q(ik) (MSC NASTRAN's PK method), with modes
//! tracked by eigenvector correlation (never by index or magnitude order: modes cross in
//! frequency and exchange damping along a sweep).
//!
//! # State-space sweep ([`state_space_sweep`])
//! The RFA is fitted once ([`crate::unified::aeroelastic::prepare`]); at every sweep point the
//! flight condition (V, ρ; Mach and trim unchanged, i.e. the tabulated aerodynamics of the case
//! Mach are used at every point, NASTRAN's "non-matched" analysis) is substituted by
//! [`crate::unified::aeroelastic::finish`] and the eigenpairs of the modal A (x = [ξ, ξ̇, x_a],
//! Eqs. 6/25) are computed. Roots named `lag` or zero-to-rounding by
//! [`crate::analysis::name_roots`] are never tracked; of each conjugate pair only Im λ > 0 is
//! kept. The points are solved on every core ([`TrackOptions::threads`]; each point is the same
//! computation on any thread, so the result does not depend on it); the mode tracking then runs
//! in sweep order. `bench_model` measures the 100-point sweep of the 13-mode case on 1 and on
//! all threads in one run (2 cores: 1.98×).
//!
//! # p-k sweep ([`pk_sweep`])
//! Structural modes only (no controls, no RFA). For every speed V and every mode j, with the
//! internal sign (force = +q Q ξ):
//!
//! ```text
//! A_pk(k) = [ 0                 I                          ]
//!           [ −M⁻¹(K − q Q_R)   −M⁻¹(C − q (b/V) Q_I / k)  ],   Q_R + i Q_I = Q(ik)
//! ```
//!
//! is formed, the eigenvalue tracked to mode j is taken, and k ← |Im λ| b / V until
//! |Δk| ≤ `tol` (default 1e-6) or `max_iter` (50) iterations. Q(ik) is interpolated
//! **piecewise linearly in k, separately in Re and Im** (NASTRAN's default linear
//! interpolation for PK); a k = 0 entry is prepended when the table has none
//! (Re Q(0) from [`crate::rfa::extrapolate_q0`], Im Q(0) = 0), so on (0, k₁] the damping matrix
//! Q_I/k is the constant slope Im Q(ik₁)/k₁ of the smallest tabulated k; above k_max the table
//! is held constant (counted in a warning). At Re λ = 0 the p-k eigenproblem is exactly the
//! flutter determinant, so its crossing speed does not depend on the p-k damping
//! approximation.
//!
//! # Mode tracking
//! The correlation of two eigenvectors is MAC = |a^H b|² / (|a|² |b|²) over their structural
//! part [ξ, ξ̇] (the first 2n entries; ξ̇ = λ ξ, so the correlation also weighs eigenvalue
//! proximity). Branch labels come from the first point: the named roots with Im λ > 0 plus the
//! real roots with |λ| ≤ `real_root_max` (default: the lowest in-vacuo elastic ω, 1 rad/s
//! without elastic modes). At each later point the branches are assigned to the candidate roots
//! (Im λ ≥ 0, not lag, not zero) by the Hungarian algorithm maximising the total MAC against
//! each branch's last vector; an assignment below `min_mac` leaves the branch missing at that
//! point. In p-k the reference of mode j is its converged vector at the previous speed (at the
//! first speed the in-vacuo [e_j, iω_j e_j]), and inside the k iteration all modes are assigned
//! jointly, so two modes never take the same root.
//!
//! # Crossings
//! Flutter: a tracked branch whose Re λ goes from definitely negative to definitely positive
//! (|Re λ| > max(1e-7 |λ|, 1e-10 ‖A‖), so undamped modes without aerodynamic coupling and
//! rounding never count). If the unstable side is a real root it is a divergence instead.
//! Divergence is also detected independently of the branches: a positive real root at point i
//! whose best-correlated predecessor at i−1 had Re λ < 0. A positive real root counts only once
//! its nondimensional growth rate Re λ·b/V reaches `divergence_min_p` (1e-4): nominally zero
//! rigid-body roots wander around zero by the accuracy of the data. Branches already unstable at
//! their first point are reported in `warnings` (no crossing can be bracketed). The crossing is linear interpolation
//! in the sweep variable (true speed for a velocity sweep, equivalent airspeed for a fixed-Mach
//! density sweep) between the bracketing points, t = Re₀/(Re₀ − Re₁); the frequency is
//! interpolated with the same t (0 for divergence); q and ρ follow from the interpolated speeds.

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;
use thiserror::Error;

use crate::analysis::{self, EigenError};
use crate::model::{Case, ModeKind};
use crate::rfa::{self, GafTable};
use crate::unified::aeroelastic::{self, CaseMatrices, PipelineError, Prepared};

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

#[derive(Debug, Error)]
pub enum FlutterError {
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error(transparent)]
    Eigen(#[from] EigenError),
    #[error("flutter sweep: {0}")]
    Input(String),
}

/// One flight condition of a sweep. `eas` is the equivalent airspeed for the sweep's reference
/// density (equal to `v` in a velocity sweep).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlightPoint {
    pub v: f64,
    pub rho: f64,
    pub eas: f64,
}

impl FlightPoint {
    pub fn q(&self) -> f64 {
        0.5 * self.rho * self.v * self.v
    }
}

/// What is swept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum SweepKind {
    /// True airspeed at fixed density.
    Velocity { rho: f64 },
    /// Fixed true airspeed (so the case Mach and its tables stay valid), density varied; the
    /// sweep values are equivalent airspeeds at `rho_ref`: ρ = ρ_ref (EAS / V)².
    FixedMach { v: f64, rho_ref: f64 },
}

impl SweepKind {
    pub fn name(&self) -> &'static str {
        match self {
            SweepKind::Velocity { .. } => "velocity",
            SweepKind::FixedMach { .. } => "fixed-mach",
        }
    }
    fn rho_ref(&self) -> f64 {
        match *self {
            SweepKind::Velocity { rho } => rho,
            SweepKind::FixedMach { rho_ref, .. } => rho_ref,
        }
    }
}

/// The flight points of a sweep over `values` (true speeds, or equivalent airspeeds for
/// [`SweepKind::FixedMach`]). Values must be finite and > 0.
pub fn sweep_points(kind: &SweepKind, values: &[f64]) -> Result<Vec<FlightPoint>, FlutterError> {
    if values.is_empty() {
        return Err(FlutterError::Input("no sweep points".into()));
    }
    if let Some(v) = values.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
        return Err(FlutterError::Input(format!("sweep value {v} is not finite and > 0")));
    }
    let check = |name: &str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(())
        } else {
            Err(FlutterError::Input(format!("{name} = {x} is not finite and > 0")))
        }
    };
    Ok(match *kind {
        SweepKind::Velocity { rho } => {
            check("density", rho)?;
            values.iter().map(|&v| FlightPoint { v, rho, eas: v }).collect()
        }
        SweepKind::FixedMach { v, rho_ref } => {
            check("speed", v)?;
            check("reference density", rho_ref)?;
            values.iter().map(|&e| FlightPoint { v, rho: rho_ref * (e / v).powi(2), eas: e }).collect()
        }
    })
}

/// Tracking options.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackOptions {
    /// Assignments with a MAC below this leave the branch missing at that point.
    pub min_mac: f64,
    /// Real roots with |λ| at most this are tracked from the first point (rad/s). `None`: the
    /// lowest in-vacuo elastic frequency, or 1 rad/s without elastic modes.
    pub real_root_max: Option<f64>,
    /// A positive real root counts as divergence only once its nondimensional growth rate
    /// Re λ · b / V reaches this value: nominally zero rigid-body roots (no restoring force, a
    /// rigid column of Q(0) that is zero only to the accuracy of the panel data) wander around
    /// zero without meaning.
    pub divergence_min_p: f64,
    /// Threads that solve the sweep's points (None: one per core). The results do not depend on
    /// it (each point is the same computation on any thread).
    pub threads: Option<usize>,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions { min_mac: 0.2, real_root_max: None, divergence_min_p: 1e-4, threads: None }
    }
}

/// p-k options.
#[derive(Debug, Clone, PartialEq)]
pub struct PkOptions {
    pub tol: f64,
    pub max_iter: usize,
    pub track: TrackOptions,
}

impl Default for PkOptions {
    fn default() -> Self {
        PkOptions { tol: 1e-6, max_iter: 50, track: TrackOptions::default() }
    }
}

/// A tracked branch's root at one point.
#[derive(Debug, Clone, Serialize)]
pub struct BranchPoint {
    pub mode: String,
    pub re: f64,
    pub im: f64,
    pub freq_hz: f64,
    /// −Re λ / |λ| (None for λ = 0).
    pub zeta: Option<f64>,
    /// Correlation with the branch's previous vector (1 at the first point).
    pub mac: f64,
    /// p-k: converged reduced frequency.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<f64>,
    /// p-k: k iterations used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    /// p-k: false when the k iteration hit `max_iter`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub converged: Option<bool>,
}

/// One sweep point: the flight condition and every branch present there.
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    pub speed: f64,
    pub eas: f64,
    pub density: f64,
    pub dynamic_pressure: f64,
    pub branches: Vec<BranchPoint>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CrossingKind {
    Flutter,
    Divergence,
}

impl CrossingKind {
    pub fn name(self) -> &'static str {
        match self {
            CrossingKind::Flutter => "flutter",
            CrossingKind::Divergence => "divergence",
        }
    }
}

/// A stability crossing, interpolated between the bracketing sweep points.
#[derive(Debug, Clone, Serialize)]
pub struct Crossing {
    pub mode: String,
    pub kind: CrossingKind,
    /// True airspeed.
    pub speed: f64,
    pub eas: f64,
    pub density: f64,
    pub dynamic_pressure: f64,
    pub frequency_hz: f64,
    /// Indices of the bracketing sweep points.
    pub between: (usize, usize),
}

/// Per-branch tracking summary.
#[derive(Debug, Clone, Serialize)]
pub struct BranchInfo {
    pub mode: String,
    /// Smallest assignment MAC along the sweep (confidence of the tracking).
    pub min_mac: f64,
    /// Points at which the branch had no acceptable assignment.
    pub missing_points: usize,
}

/// Result of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct FlutterResult {
    /// "state-space" or "pk".
    pub method: String,
    pub sweep_kind: SweepKind,
    pub branches: Vec<BranchInfo>,
    pub crossings: Vec<Crossing>,
    pub sweep: Vec<SweepPoint>,
    pub warnings: Vec<String>,
}

impl FlutterResult {
    /// The crossings of one kind, lowest sweep value first.
    pub fn first(&self, kind: CrossingKind) -> Option<&Crossing> {
        self.crossings.iter().filter(|c| c.kind == kind).min_by(|a, b| a.eas.total_cmp(&b.eas))
    }
}

// ---------------------------------------------------------------------------------------------
// Correlation and assignment
// ---------------------------------------------------------------------------------------------

/// MAC = |a^H b|² / (|a|² |b|²) (0 if either vector is zero).
pub fn mac(a: &DVector<Complex<f64>>, b: &DVector<Complex<f64>>) -> f64 {
    let n = a.len().min(b.len());
    let mut dot = Complex::new(0.0, 0.0);
    let (mut na, mut nb) = (0.0, 0.0);
    for i in 0..n {
        dot += a[i].conj() * b[i];
        na += a[i].norm_sqr();
        nb += b[i].norm_sqr();
    }
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot.norm_sqr() / (na * nb)
    }
}

/// Minimum-cost assignment of rows to columns (Hungarian algorithm with potentials, O(n²m)).
/// Returns for each row its column, `None` only for rows left over when there are more rows
/// than columns.
pub fn hungarian(cost: &DMatrix<f64>) -> Vec<Option<usize>> {
    let (n, m) = cost.shape();
    if n == 0 {
        return Vec::new();
    }
    if m == 0 {
        return vec![None; n];
    }
    if n > m {
        let t = hungarian(&cost.transpose());
        let mut out = vec![None; n];
        for (col, row) in t.iter().enumerate() {
            if let Some(r) = row {
                out[*r] = Some(col);
            }
        }
        return out;
    }
    // 1-based arrays of the classical formulation; p[j] = row matched to column j.
    let inf = f64::INFINITY;
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![inf; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = inf;
            let mut j1 = 0;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[(i0 - 1, j - 1)] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![None; n];
    for j in 1..=m {
        if p[j] != 0 {
            out[p[j] - 1] = Some(j - 1);
        }
    }
    out
}

/// Assign references to candidate vectors maximising the total MAC: (candidate, MAC) per
/// reference.
pub fn assign_by_mac(refs: &[DVector<Complex<f64>>], cands: &[DVector<Complex<f64>>]) -> Vec<Option<(usize, f64)>> {
    let macs = DMatrix::from_fn(refs.len(), cands.len(), |i, j| mac(&refs[i], &cands[j]));
    let cost = macs.map(|x| 1.0 - x);
    hungarian(&cost).into_iter().enumerate().map(|(i, c)| c.map(|j| (j, macs[(i, j)]))).collect()
}

// ---------------------------------------------------------------------------------------------
// Generic tracking over a sweep
// ---------------------------------------------------------------------------------------------

/// A root offered to the tracker: eigenvalue (Im ≥ 0) and structural part [ξ, ξ̇].
#[derive(Debug, Clone)]
struct Candidate {
    value: Complex<f64>,
    vector: DVector<Complex<f64>>,
    name: String,
}

/// Zero tolerance on Re λ for a root of a matrix with max-abs entry `scale`.
fn re_tol(l: Complex<f64>, scale: f64) -> f64 {
    (1e-7 * l.norm()).max(1e-10 * scale)
}

fn branch_point(mode: &str, l: Complex<f64>, mac: f64) -> BranchPoint {
    let wn = l.norm();
    BranchPoint {
        mode: mode.to_string(),
        re: l.re,
        im: l.im,
        freq_hz: l.im.abs() / TWO_PI,
        zeta: (wn > 0.0).then(|| -l.re / wn),
        mac,
        k: None,
        iterations: None,
        converged: None,
    }
}

fn unique_names(names: Vec<String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::with_capacity(names.len());
    for nm in names {
        let mut cand = nm.clone();
        let mut i = 2;
        while out.contains(&cand) {
            cand = format!("{nm}#{i}");
            i += 1;
        }
        out.push(cand);
    }
    out
}

/// Per-point tracker data kept for crossing detection.
struct PointData {
    fp: FlightPoint,
    /// Matrix scale (max |A|) for the zero tolerance.
    scale: f64,
    /// Per branch: (λ, MAC) if assigned.
    values: Vec<Option<(Complex<f64>, f64)>>,
    /// Candidates for the independent divergence detector (real roots and their
    /// predecessors), with the branch each was assigned to.
    cands: Vec<Candidate>,
    owner: Vec<Option<usize>>,
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

fn crossing_at(kind: &SweepKind, a: &FlightPoint, b: &FlightPoint, t: f64) -> (f64, f64, f64, f64) {
    let v = lerp(a.v, b.v, t);
    let eas = lerp(a.eas, b.eas, t);
    let rho_ref = kind.rho_ref();
    let rho = rho_ref * (eas / v).powi(2);
    (v, eas, rho, 0.5 * rho_ref * eas * eas)
}

/// Crossings of the tracked branches and of real roots (see the module doc).
fn detect_crossings(
    kind: &SweepKind,
    names: &[String],
    pts: &[PointData],
    b: f64,
    opts: &TrackOptions,
) -> Vec<Crossing> {
    let mut out = Vec::new();
    let is_real = |l: Complex<f64>| l.im.abs() <= 1e-9 * l.norm().max(1e-300);
    let significant = |l: Complex<f64>, fp: &FlightPoint| !is_real(l) || l.re * b / fp.v >= opts.divergence_min_p;
    for (br, name) in names.iter().enumerate() {
        // last definitely negative point, and the first positive point after it
        let mut last_neg: Option<(usize, Complex<f64>)> = None;
        let mut pending: Option<(usize, Complex<f64>)> = None;
        for (i, p) in pts.iter().enumerate() {
            let Some((l, _)) = p.values[br] else { continue };
            let tol = re_tol(l, p.scale);
            if l.re < -tol {
                last_neg = Some((i, l));
                pending = None;
            } else if l.re > tol && last_neg.is_some() {
                let (i1, l1) = *pending.get_or_insert((i, l));
                if significant(l, &p.fp) {
                    let (j, l0) = last_neg.take().expect("checked");
                    pending = None;
                    let t = l0.re / (l0.re - l1.re);
                    let real = is_real(l1);
                    let kind_c = if real { CrossingKind::Divergence } else { CrossingKind::Flutter };
                    let f = if real { 0.0 } else { lerp(l0.im.abs(), l1.im.abs(), t) / TWO_PI };
                    let (v, eas, rho, q) = crossing_at(kind, &pts[j].fp, &pts[i1].fp, t);
                    out.push(Crossing {
                        mode: name.clone(),
                        kind: kind_c,
                        speed: v,
                        eas,
                        density: rho,
                        dynamic_pressure: q,
                        frequency_hz: f,
                        between: (j, i1),
                    });
                }
            }
        }
    }
    // Independent real-root divergence: a positive real root whose predecessor was stable.
    for i in 1..pts.len() {
        let (p0, p1) = (&pts[i - 1], &pts[i]);
        for c in &p1.cands {
            let l = c.value;
            if l.im != 0.0 || l.re <= re_tol(l, p1.scale) || !significant(l, &p1.fp) {
                continue;
            }
            let best = p0
                .cands
                .iter()
                .enumerate()
                .map(|(k, c0)| (k, mac(&c0.vector, &c.vector)))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let Some((k0, _)) = best else { continue };
            let l0 = p0.cands[k0].value;
            if l0.re >= -re_tol(l0, p0.scale) {
                continue;
            }
            let mode = match p0.owner[k0] {
                Some(b) => names[b].clone(),
                None => p0.cands[k0].name.clone(),
            };
            if out.iter().any(|x: &Crossing| x.kind == CrossingKind::Divergence && x.mode == mode && x.between.1 == i) {
                continue;
            }
            let t = l0.re / (l0.re - l.re);
            let (v, eas, rho, q) = crossing_at(kind, &p0.fp, &p1.fp, t);
            out.push(Crossing {
                mode,
                kind: CrossingKind::Divergence,
                speed: v,
                eas,
                density: rho,
                dynamic_pressure: q,
                frequency_hz: 0.0,
                between: (i - 1, i),
            });
        }
    }
    out.sort_by(|a, b| a.eas.total_cmp(&b.eas));
    out
}

/// p-k per mode and point: (converged k, iterations, converged).
type PkInfo = (f64, usize, bool);

fn result_from(
    method: &str,
    kind: SweepKind,
    names: &[String],
    pts: &[PointData],
    extra: Option<&[Vec<PkInfo>]>,
    b: f64,
    opts: &TrackOptions,
) -> FlutterResult {
    let crossings = detect_crossings(&kind, names, pts, b, opts);
    let mut warnings = Vec::new();
    for (b, name) in names.iter().enumerate() {
        if let Some((i, (l, _))) = pts.iter().enumerate().find_map(|(i, p)| p.values[b].map(|x| (i, x))) {
            if l.re > re_tol(l, pts[i].scale) {
                warnings.push(format!(
                    "branch {name} is already unstable at its first point (V = {:.2}, EAS = {:.2}, Re = {:.4}, f = {:.3} Hz): \
                     no crossing can be bracketed for it (for a state-space sweep check the RFA fit at low k)",
                    pts[i].fp.v,
                    pts[i].fp.eas,
                    l.re,
                    l.im.abs() / TWO_PI
                ));
            }
        }
    }
    let mut info: Vec<BranchInfo> =
        names.iter().map(|n| BranchInfo { mode: n.clone(), min_mac: 1.0, missing_points: 0 }).collect();
    let sweep = pts
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut branches = Vec::new();
            for (b, v) in p.values.iter().enumerate() {
                match v {
                    Some((l, m)) => {
                        info[b].min_mac = info[b].min_mac.min(*m);
                        let mut bp = branch_point(&names[b], *l, *m);
                        if let Some(x) = extra {
                            let (k, it, conv) = x[i][b];
                            bp.k = Some(k);
                            bp.iterations = Some(it);
                            bp.converged = Some(conv);
                        }
                        branches.push(bp);
                    }
                    None => info[b].missing_points += 1,
                }
            }
            SweepPoint { speed: p.fp.v, eas: p.fp.eas, density: p.fp.rho, dynamic_pressure: p.fp.q(), branches }
        })
        .collect();
    FlutterResult { method: method.to_string(), sweep_kind: kind, branches: info, crossings, sweep, warnings }
}

fn max_abs(a: &DMatrix<f64>) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Split eigenpairs into candidates: Im λ > 0 or real (Im set to exactly 0), structural part
/// `n2` entries.
fn split_candidates(
    pairs: &[analysis::EigenPair],
    names: &[String],
    n2: usize,
    skip: impl Fn(&str) -> bool,
) -> Vec<Candidate> {
    let mut out = Vec::new();
    for (pair, nm) in pairs.iter().zip(names) {
        if skip(nm) {
            continue;
        }
        let l = pair.value;
        let real_tol = 1e-12 * l.norm().max(1e-300);
        let value = if l.im.abs() <= real_tol {
            Complex::new(l.re, 0.0)
        } else if l.im > 0.0 {
            l
        } else {
            continue;
        };
        let vector = pair.vector.rows(0, n2).into_owned();
        out.push(Candidate { value, vector, name: nm.clone() });
    }
    out
}

fn lowest_elastic_omega(k: &DMatrix<f64>, m: &DMatrix<f64>, kinds: &[ModeKind]) -> f64 {
    let w = (0..k.nrows())
        .filter(|&i| kinds[i] == ModeKind::Elastic && m[(i, i)] > 0.0 && k[(i, i)] > 0.0)
        .map(|i| (k[(i, i)] / m[(i, i)]).sqrt())
        .fold(f64::INFINITY, f64::min);
    if w.is_finite() {
        w
    } else {
        1.0
    }
}

// ---------------------------------------------------------------------------------------------
// State-space sweep
// ---------------------------------------------------------------------------------------------

/// Velocity or density sweep of the assembled RFA state space (see the module doc).
/// `progress` is called once per finished point.
pub fn state_space_sweep(
    case: &Case,
    prep: &Prepared,
    kind: SweepKind,
    points: &[FlightPoint],
    opts: &TrackOptions,
    progress: &mut dyn FnMut(),
) -> Result<FlutterResult, FlutterError> {
    if points.is_empty() {
        return Err(FlutterError::Input("no sweep points".into()));
    }
    let n = prep.mode_idx.len();
    let kinds: Vec<ModeKind> = prep.mode_idx.iter().map(|&i| case.modes[i].kind).collect();
    let real_max =
        opts.real_root_max.unwrap_or_else(|| lowest_elastic_omega(&prep.structure.k, &prep.structure.m, &kinds));
    // Each point is flown trimmed (the trim of `crate::unified::trim` at its q), so a sweep
    // point is the model `assemble --at` gives there.
    let trim_law = crate::unified::trim::TrimLaw::new(case);
    let solve = |fp: &FlightPoint| -> Result<(f64, Vec<Candidate>), FlutterError> {
        let mut fc = case.flight.clone();
        fc.v = fp.v;
        fc.rho = fp.rho;
        let trim = trim_law.at(fc.q());
        fc.alpha0_rad = trim.alpha0_rad;
        fc.theta0_rad = trim.theta0_rad;
        let d = trim.derivatives(case.derivatives.as_ref());
        let res = aeroelastic::finish_with(case, prep, &fc, d.as_ref())?;
        let asm = &res.assembled;
        let a = &asm.model.a;
        let scale = max_abs(a);
        let pairs = analysis::eig(a, &format!("A at V = {} m/s, rho = {}", fp.v, fp.rho))?;
        let parts = analysis::participations(asm, &pairs);
        let values: Vec<Complex<f64>> = pairs.iter().map(|p| p.value).collect();
        let root_names = analysis::name_roots(&values, &parts, &analysis::weights(asm), scale);
        let cands = split_candidates(&pairs, &root_names, 2 * n, |nm| nm == "lag" || analysis::is_zero_mode(nm));
        Ok((scale, cands))
    };
    let solved = solve_points(points, opts.threads, &solve, progress)?;
    let mut names: Vec<String> = Vec::new();
    let mut refs: Vec<DVector<Complex<f64>>> = Vec::new();
    let mut pts: Vec<PointData> = Vec::with_capacity(points.len());
    // Mode tracking runs in sweep order (each point's branches follow the previous point's).
    for (i, (fp, (scale, cands))) in points.iter().zip(solved).enumerate() {
        let mut values_b = Vec::new();
        let mut owner = vec![None; cands.len()];
        if i == 0 {
            let mut nm = Vec::new();
            // branches in order of increasing frequency, then |λ| (display order only)
            let mut sel: Vec<usize> =
                (0..cands.len()).filter(|&c| cands[c].value.im > 0.0 || cands[c].value.norm() <= real_max).collect();
            sel.sort_by(|&a, &b| {
                let (x, y) = (cands[a].value, cands[b].value);
                x.im.total_cmp(&y.im).then(x.norm().total_cmp(&y.norm()))
            });
            for c_idx in sel {
                let c = &cands[c_idx];
                nm.push(c.name.clone());
                refs.push(c.vector.clone());
                owner[c_idx] = Some(values_b.len());
                values_b.push(Some((c.value, 1.0)));
            }
            names = unique_names(nm);
            if names.is_empty() {
                return Err(FlutterError::Input(format!(
                    "no oscillatory or near-zero real root to track at the first point (V = {})",
                    fp.v
                )));
            }
        } else {
            let vecs: Vec<DVector<Complex<f64>>> = cands.iter().map(|c| c.vector.clone()).collect();
            for (b, asg) in assign_by_mac(&refs, &vecs).into_iter().enumerate() {
                match asg {
                    Some((c, m)) if m >= opts.min_mac => {
                        refs[b] = cands[c].vector.clone();
                        owner[c] = Some(b);
                        values_b.push(Some((cands[c].value, m)));
                    }
                    _ => values_b.push(None),
                }
            }
        }
        pts.push(PointData { fp: *fp, scale, values: values_b, cands, owner });
    }
    Ok(result_from("state-space", kind, &names, &pts, None, case.reference.b_semichord, opts))
}

/// `solve` at every point, on `threads` threads (None: every core), in sweep order (see
/// [`crate::par::map_ordered`]: the same bits in any order); `progress` once per finished point
/// (on this thread). The first error in sweep order wins.
fn solve_points<T: Send>(
    points: &[FlightPoint],
    threads: Option<usize>,
    solve: &(dyn Fn(&FlightPoint) -> Result<T, FlutterError> + Sync),
    progress: &mut dyn FnMut(),
) -> Result<Vec<T>, FlutterError> {
    crate::par::map_ordered(points.len(), threads, &|i| solve(&points[i]), progress).into_iter().collect()
}

// ---------------------------------------------------------------------------------------------
// p-k
// ---------------------------------------------------------------------------------------------

/// Structural model and tabulated Q(ik) over the structural modes, for [`pk_sweep`].
#[derive(Debug, Clone)]
pub struct PkModel {
    pub m: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub k: DMatrix<f64>,
    /// n × n, internal sign (force = +q Q ξ), with a k = 0 entry.
    pub table: GafTable,
    /// Semi-chord b of k = ω b / V.
    pub b: f64,
    /// Branch names (`rigid:<mode>` / `elastic:<mode>`, as the state-space naming of cases
    /// without unit rigid modes).
    pub names: Vec<String>,
    pub kinds: Vec<ModeKind>,
}

impl PkModel {
    /// From structural matrices and an n × n (or n × (n + controls): the control columns are
    /// dropped) table.
    pub fn new(
        m: DMatrix<f64>,
        c: DMatrix<f64>,
        k: DMatrix<f64>,
        table: &GafTable,
        b: f64,
        names: Vec<String>,
        kinds: Vec<ModeKind>,
    ) -> Result<Self, FlutterError> {
        let n = m.nrows();
        let bad = |what: String| Err(FlutterError::Input(what));
        if m.shape() != (n, n) || c.shape() != (n, n) || k.shape() != (n, n) {
            return bad(format!("p-k: M, C, K must be {n}x{n}"));
        }
        if names.len() != n || kinds.len() != n {
            return bad(format!("p-k: {n} modes but {} names and {} kinds", names.len(), kinds.len()));
        }
        if table.n_rows() != n || table.n_cols() < n {
            return bad(format!("p-k: table is {}x{}, the structure has {n} modes", table.n_rows(), table.n_cols()));
        }
        if !(b.is_finite() && b > 0.0) {
            return bad(format!("p-k: semi-chord b = {b} is not finite and > 0"));
        }
        table.validate().map_err(|e| FlutterError::Input(format!("p-k: {e}")))?;
        let mut ks = table.k.clone();
        let mut qs: Vec<DMatrix<Complex<f64>>> = table.q.iter().map(|q| q.columns(0, n).into_owned()).collect();
        if ks[0] > 0.0 {
            let sq = GafTable { k: ks.clone(), q: qs.clone() };
            let q0 = rfa::extrapolate_q0(&sq);
            ks.insert(0, 0.0);
            qs.insert(0, q0.map(|x| Complex::new(x, 0.0)));
        }
        Ok(PkModel { m, c, k, table: GafTable { k: ks, q: qs }, b, names, kinds })
    }

    /// The selected modes of a case (the same `mode_idx` a [`Prepared`] holds) and its Mach set
    /// `mach_set`.
    pub fn from_case(
        case: &Case,
        mats: &CaseMatrices,
        mode_idx: &[usize],
        mach_set: usize,
    ) -> Result<Self, FlutterError> {
        let mt = mats.aero.get(mach_set).ok_or_else(|| {
            FlutterError::Input(format!("Mach set {mach_set} does not exist ({} sets)", mats.aero.len()))
        })?;
        let n = mode_idx.len();
        let s = &mats.structure;
        let pick = |a: &DMatrix<f64>| DMatrix::from_fn(n, n, |i, j| a[(mode_idx[i], mode_idx[j])]);
        let q = mt.table.q.iter().map(|q| DMatrix::from_fn(n, n, |i, j| q[(mode_idx[i], mode_idx[j])])).collect();
        let table = GafTable { k: mt.table.k.clone(), q };
        let kinds: Vec<ModeKind> = mode_idx.iter().map(|&i| case.modes[i].kind).collect();
        let names = mode_labels(case, mode_idx);
        PkModel::new(pick(&s.m), pick(&s.c), pick(&s.k), &table, case.reference.b_semichord, names, kinds)
    }

    /// The fitted RFA of a [`Prepared`] (before derivative substitution) sampled at k = 0 and
    /// 200 log-spaced k from 1e-3 to 2·k_max of the fitted table: p-k on the *fitted* Q, which
    /// isolates the fit error from the method (at a crossing, p-k and the state space solve the
    /// same determinant).
    pub fn from_rfa(case: &Case, prep: &Prepared) -> Result<Self, FlutterError> {
        let k_top = 2.0 * prep.report.k.last().copied().unwrap_or(1.0).max(1e-2);
        let mut ks = vec![0.0];
        let n_pts = 200;
        for i in 0..n_pts {
            ks.push(1e-3 * (k_top / 1e-3).powf(i as f64 / (n_pts - 1) as f64));
        }
        let q = ks.iter().map(|&k| prep.rfa.eval_k(k)).collect();
        let table = GafTable { k: ks, q };
        let kinds: Vec<ModeKind> = prep.mode_idx.iter().map(|&i| case.modes[i].kind).collect();
        let names = mode_labels(case, &prep.mode_idx);
        let s = &prep.structure;
        PkModel::new(s.m.clone(), s.c.clone(), s.k.clone(), &table, case.reference.b_semichord, names, kinds)
    }

    /// (Q_R, Q_I/k) at reduced frequency k ≥ 0 (module doc), and whether k was above k_max.
    pub fn interpolate(&self, k: f64) -> (DMatrix<f64>, DMatrix<f64>, bool) {
        let ks = &self.table.k;
        let qs = &self.table.q;
        let last = ks.len() - 1;
        if k >= ks[last] {
            let q = &qs[last];
            return (q.map(|z| z.re), q.map(|z| z.im / ks[last]), k > ks[last]);
        }
        // segment [ks[i], ks[i+1]] containing k (ks[0] = 0)
        let i = ks.partition_point(|&x| x <= k).saturating_sub(1).min(last - 1);
        let t = (k - ks[i]) / (ks[i + 1] - ks[i]);
        let qr = DMatrix::from_fn(qs[0].nrows(), qs[0].ncols(), |r, c| lerp(qs[i][(r, c)].re, qs[i + 1][(r, c)].re, t));
        let qik = if i == 0 {
            // Im Q is linear from 0 on [0, k₁]: Q_I/k is the slope at k₁.
            qs[1].map(|z| z.im / ks[1])
        } else {
            DMatrix::from_fn(qs[0].nrows(), qs[0].ncols(), |r, c| lerp(qs[i][(r, c)].im, qs[i + 1][(r, c)].im, t) / k)
        };
        (qr, qik, false)
    }

    /// A_pk(k) at speed v, density rho (module doc).
    pub fn matrix(&self, minv: &DMatrix<f64>, v: f64, rho: f64, k: f64) -> (DMatrix<f64>, bool) {
        let n = self.m.nrows();
        let q = 0.5 * rho * v * v;
        let (qr, qik, above) = self.interpolate(k);
        let kk = -(minv * (&self.k - qr * q));
        let cc = -(minv * (&self.c - qik * (q * self.b / v)));
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..n {
            a[(i, n + i)] = 1.0;
        }
        a.view_mut((n, 0), (n, n)).copy_from(&kk);
        a.view_mut((n, n), (n, n)).copy_from(&cc);
        (a, above)
    }
}

/// `rigid:<mode>` / `elastic:<mode>` labels of the selected modes.
pub(crate) fn mode_labels(case: &Case, mode_idx: &[usize]) -> Vec<String> {
    mode_idx
        .iter()
        .map(|&i| {
            let md = &case.modes[i];
            format!("{}:{}", if md.kind == ModeKind::Rigid { "rigid" } else { "elastic" }, md.name)
        })
        .collect()
}

fn pk_candidates(a: &DMatrix<f64>, name: &str) -> Result<Vec<Candidate>, FlutterError> {
    let pairs = analysis::eig(a, name)?;
    let names: Vec<String> = (0..pairs.len()).map(|i| format!("root{i}")).collect();
    let n2 = a.nrows();
    Ok(split_candidates(&pairs, &names, n2, |_| false))
}

/// p-k sweep over the points (module doc). Real roots of A_pk(0) feed the independent
/// divergence detector.
pub fn pk_sweep(
    model: &PkModel,
    kind: SweepKind,
    points: &[FlightPoint],
    opts: &PkOptions,
    progress: &mut dyn FnMut(),
) -> Result<FlutterResult, FlutterError> {
    if points.is_empty() {
        return Err(FlutterError::Input("no sweep points".into()));
    }
    let n = model.m.nrows();
    let minv =
        model.m.clone().try_inverse().ok_or_else(|| FlutterError::Input("p-k: the mass matrix is singular".into()))?;
    // in-vacuo references [e_j, iω_j e_j] and frequencies
    let omega: Vec<f64> = (0..n).map(|j| (model.k[(j, j)].max(0.0) / model.m[(j, j)]).sqrt()).collect();
    let mut refs: Vec<DVector<Complex<f64>>> = (0..n)
        .map(|j| {
            let mut v = DVector::from_element(2 * n, Complex::new(0.0, 0.0));
            v[j] = Complex::new(1.0, 0.0);
            v[n + j] = Complex::new(0.0, omega[j]);
            v
        })
        .collect();
    let mut omega_prev = omega.clone();
    let mut pts = Vec::with_capacity(points.len());
    let mut extra = Vec::with_capacity(points.len());
    let mut n_unconverged = 0usize;
    let mut n_above = 0usize;
    let mut n_weak = 0usize;
    for fp in points {
        let (v, rho) = (fp.v, fp.rho);
        let mut new_refs = refs.clone();
        let mut values = Vec::with_capacity(n);
        let mut ex = Vec::with_capacity(n);
        let mut scale = 0.0f64;
        for j in 0..n {
            let mut k = omega_prev[j] * model.b / v;
            let mut it = 0;
            let mut converged = false;
            let mut chosen: Option<(Candidate, f64)> = None;
            while it < opts.max_iter.max(1) {
                it += 1;
                let (a, above) = model.matrix(&minv, v, rho, k);
                if above {
                    n_above += 1;
                }
                scale = scale.max(max_abs(&a));
                let cands = pk_candidates(&a, &format!("A_pk at V = {v}, mode {}", model.names[j]))?;
                let vecs: Vec<DVector<Complex<f64>>> = cands.iter().map(|c| c.vector.clone()).collect();
                let asg = assign_by_mac(&refs, &vecs);
                let (c, m) = match asg[j] {
                    Some(x) => x,
                    None => vecs
                        .iter()
                        .enumerate()
                        .map(|(i, x)| (i, mac(&refs[j], x)))
                        .max_by(|a, b| a.1.total_cmp(&b.1))
                        .ok_or_else(|| FlutterError::Input("p-k: no candidate root".into()))?,
                };
                let k_new = cands[c].value.im.abs() * model.b / v;
                chosen = Some((cands[c].clone(), m));
                if (k_new - k).abs() <= opts.tol {
                    converged = true;
                    k = k_new;
                    break;
                }
                k = k_new;
            }
            if !converged {
                n_unconverged += 1;
            }
            let (cand, m) = chosen.expect("at least one iteration");
            if m < opts.track.min_mac {
                n_weak += 1;
            }
            omega_prev[j] = cand.value.im.abs();
            new_refs[j] = cand.vector.clone();
            values.push(Some((cand.value, m)));
            ex.push((k, it, converged));
        }
        refs = new_refs;
        // divergence detector: real roots of A_pk(0)
        let (a0, _) = model.matrix(&minv, v, rho, 0.0);
        let cands = pk_candidates(&a0, &format!("A_pk(0) at V = {v}"))?;
        let owner = cands
            .iter()
            .map(|c| (0..n).map(|j| (j, mac(&refs[j], &c.vector))).max_by(|a, b| a.1.total_cmp(&b.1)).map(|x| x.0))
            .collect();
        pts.push(PointData { fp: *fp, scale, values, cands, owner });
        extra.push(ex);
        progress();
    }
    let mut warnings = Vec::new();
    if n_unconverged > 0 {
        warnings.push(format!(
            "p-k: {n_unconverged} mode/speed iterations did not converge to |dk| <= {} in {} iterations",
            opts.tol, opts.max_iter
        ));
    }
    if n_above > 0 {
        warnings.push(format!(
            "p-k: {n_above} evaluations above the table's k_max = {} (Q held constant there)",
            model.table.k_max()
        ));
    }
    if n_weak > 0 {
        warnings.push(format!("p-k: {n_weak} mode/speed assignments had a MAC below {}", opts.track.min_mac));
    }
    let mut res = result_from("pk", kind, &model.names, &pts, Some(&extra), model.b, &opts.track);
    warnings.append(&mut res.warnings);
    res.warnings = warnings;
    Ok(res)
}
