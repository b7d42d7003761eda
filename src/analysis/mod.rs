//! Analysis of assembled models: eigenvalues with ωn, ζ, time constant or period, and a
//! flight-mode name for every root, chosen from its eigenvector (which states participate),
//! never from magnitude order.
//!
//! Naming rules (stability-axis eigenvector, see [`crate::axes`]):
//! - |λ| ≤ tol·‖A‖: a zero root, named by its dominant position/heading state
//!   (`x-position`, `altitude`, `y-position`, `heading`), or `rigid-zero` otherwise.
//! - Otherwise the kinetic-energy share of each group decides: longitudinal
//!   m(|u|²+|w|²) + I_yy|q|², lateral m|v|² + I_xx|p|² + I_zz|r|², elastic mode i M_ii|ξ̇_i|²,
//!   lag states (no kinetic energy; a root whose rigid and elastic energy vanish beside its
//!   lag-state part is a `lag` root).
//! - Longitudinal: |û| = |u|/V above |α| = |w|/V → `phugoid`, else `short-period`; real roots
//!   get `-1`, `-2` suffixes (paper Table 2).
//! - Lateral: complex → `dutch-roll`; real → among the roll-like ones (roll kinetic energy
//!   I_xx|p|² above yaw and sideslip, I_zz|r|² + m|v|²) the one with the largest |p|/|r| is
//!   `roll`, the one with the largest |r|/|p| among the rest is `spiral`. So a lone slow real
//!   root (p = λφ small beside r ≈ gφ/V) is the spiral, never the roll.
//! - With unsteady aerodynamics the roll subsidence can sit among the lag roots of the roll
//!   column (|λ| near V/b times a lag root) and carry more lag-state energy than kinetic: when
//!   no other root is the roll, the `lag` root with the largest roll-energy share whose kinetic
//!   energy is lateral and roll-like is named `roll`.
//! - Elastic: `elastic:<mode name>` of the mode with the largest energy (without the unit rigid
//!   modes every mode is named so, rigid ones `rigid:<mode name>`).
//! - A root that no state the namer reads carries (a model whose states are not named as the
//!   assembly names them) is `unnamed`.
//!
//! The participations come from the state names ([`name_roots_of_states`]: `xi:<mode>`,
//! `xidot:<mode>`, `lag:<l>`, stability-axis states), weighted by the modes' generalized masses
//! where they are known (an [`Assembled`] model) and unweighted otherwise (the plant's model,
//! [`ModeInfo::from_name`]).

pub mod eigen;
pub mod flutter;
pub mod gate;
pub mod recover;
pub mod zero_roots;

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use crate::axes::{self, LatVar, LongVar};
use crate::model::{ModeKind, RIGID_MODE_NAMES};
use crate::statespace::Trim;
use crate::unified::Assembled;
pub use eigen::{eig, EigenError, EigenPair};

/// A named root.
#[derive(Debug, Clone, Serialize)]
pub struct Root {
    pub re: f64,
    pub im: f64,
    pub mode: String,
    /// Natural frequency |λ| [rad/s].
    pub wn: f64,
    /// Damping ratio −Re λ / |λ| (None for λ = 0).
    pub zeta: Option<f64>,
    /// −1/Re λ for real stable roots; for unstable real roots the negative value means
    /// e-folding growth time.
    pub time_constant_s: Option<f64>,
    /// 2π/|Im λ| for complex roots.
    pub period_s: Option<f64>,
}

impl Root {
    pub fn new(l: Complex<f64>, mode: String) -> Root {
        if is_zero_mode(&mode) {
            return Root { re: l.re, im: l.im, mode, wn: l.norm(), zeta: None, time_constant_s: None, period_s: None };
        }
        let wn = l.norm();
        let real = l.im == 0.0;
        Root {
            re: l.re,
            im: l.im,
            mode,
            wn,
            zeta: (wn > 0.0).then(|| -l.re / wn),
            time_constant_s: (real && l.re != 0.0).then(|| -1.0 / l.re),
            period_s: (!real).then(|| 2.0 * std::f64::consts::PI / l.im.abs()),
        }
    }
}

/// Names given to roots that are zero to rounding (their ζ and time constant are undefined).
pub fn is_zero_mode(mode: &str) -> bool {
    matches!(mode, "x-position" | "altitude" | "y-position" | "heading" | "rigid-zero") || mode.starts_with("zero:")
}

/// A root with |λ| ≤ this · max(‖A‖, 1) (‖A‖ = max |A_ij|) is zero to rounding: the rigid-body
/// position and heading roots, which the eigensolver returns at its backward error relative to
/// the matrix scale.
pub const ZERO_ROOT_REL: f64 = 1e-9;

/// The name of a root that no state the namer reads carries ([`name_roots`]).
pub const UNNAMED: &str = "unnamed";

/// Names given to roots dominated by an elastic mode (`elastic:<mode>`).
pub fn is_elastic_mode(mode: &str) -> bool {
    mode.starts_with("elastic:")
}

/// Participation measures of one eigenvector, in stability axes.
#[derive(Debug, Clone, Default)]
pub struct Participation {
    pub u: f64,
    pub w: f64,
    pub q: f64,
    pub theta: f64,
    pub v: f64,
    pub p: f64,
    pub r: f64,
    pub phi: f64,
    pub x: f64,
    pub z: f64,
    pub y: f64,
    pub psi: f64,
    /// (mode name, M_ii |ξ̇_i|²) for elastic modes.
    pub elastic: Vec<(String, f64)>,
    /// For models without unit rigid modes: the mode with the largest mass-weighted
    /// displacement, used to name zero roots `zero:<mode>`.
    pub dominant_displacement: Option<String>,
    /// Σ_a w_a |x_a|² of the lag states, w_a the E-weighted mean generalized mass of the modes
    /// feeding lag state a.
    pub lag: f64,
}

/// Reference quantities for the energy weights.
#[derive(Debug, Clone, Copy)]
pub struct Weights {
    pub v: f64,
    pub m: f64,
    pub ixx: f64,
    pub iyy: f64,
    pub izz: f64,
}

fn group_energies(p: &Participation, w: &Weights) -> (f64, f64, f64, f64) {
    let long = w.m * (p.u * p.u + p.w * p.w) + w.iyy * p.q * p.q;
    let lat = w.m * p.v * p.v + w.ixx * p.p * p.p + w.izz * p.r * p.r;
    let el: f64 = p.elastic.iter().map(|(_, e)| e).sum();
    (long, lat, el, p.lag)
}

/// Name every root (module doc): the one namer, for analysis and for the plant's stability
/// policy. `parts[k]` is the participation of root `k`; `scale` is ‖A‖ for the zero test
/// ([`ZERO_ROOT_REL`]).
pub fn name_roots(values: &[Complex<f64>], parts: &[Participation], w: &Weights, scale: f64) -> Vec<String> {
    let n = values.len();
    let mut names = vec![String::new(); n];
    let zero_tol = ZERO_ROOT_REL * scale.max(1.0);
    let mut long_real_sp = Vec::new();
    let mut long_real_ph = Vec::new();
    let mut lat_real = Vec::new();
    let mut zeros = Vec::new();
    let mut complex_roll = false;
    // Roots named `lag` whose kinetic energy is lateral and roll-like: (root, roll-energy share).
    let mut roll_in_lag: Vec<(usize, f64)> = Vec::new();
    let roll_like = |p: &Participation| w.ixx * p.p * p.p > w.izz * p.r * p.r + w.m * p.v * p.v;
    for k in 0..n {
        let l = values[k];
        let p = &parts[k];
        if l.norm() <= zero_tol {
            zeros.push(k);
            continue;
        }
        let (e_long, e_lat, e_el, lag) = group_energies(p, w);
        let e_kin = e_long + e_lat + e_el;
        // Lag states carry the units of ξ (x_a = E ξ̇ / (λ − (V/b) r) summed): |λ|² Σ w_a |x_a|²
        // with mass weights w_a is their kinetic-energy equivalent.
        let e_lag = l.norm_sqr() * lag;
        if e_kin + e_lag == 0.0 {
            // No state the namer reads moves (a model whose states are not named as the
            // assembly names them).
            names[k] = UNNAMED.to_string();
            continue;
        }
        if e_lag > 10.0 * e_kin {
            names[k] = "lag".to_string();
            if e_lat > e_long.max(e_el) && roll_like(p) {
                roll_in_lag.push((k, w.ixx * p.p * p.p / (e_kin + e_lag)));
            }
            continue;
        }
        if e_el > e_long.max(e_lat) {
            let best = p.elastic.iter().fold(("", -1.0), |a, (nm, e)| if *e > a.1 { (nm.as_str(), *e) } else { a });
            names[k] = if best.0.contains(':') { best.0.to_string() } else { format!("elastic:{}", best.0) };
        } else if e_long >= e_lat {
            let phugoid = p.u > p.w;
            if l.im != 0.0 {
                names[k] = if phugoid { "phugoid" } else { "short-period" }.to_string();
            } else if phugoid {
                long_real_ph.push(k);
            } else {
                long_real_sp.push(k);
            }
        } else if l.im != 0.0 {
            // A complex lateral root is the Dutch roll when sideslip/yaw carry its energy; a
            // roll-dominated complex root is the roll subsidence coalesced with a lag root.
            let roll = w.ixx * p.p * p.p > w.m * p.v * p.v + w.izz * p.r * p.r;
            names[k] = if roll { "roll" } else { "dutch-roll" }.to_string();
            if roll {
                complex_roll = true;
            }
        } else {
            lat_real.push(k);
        }
    }
    let number = |idx: &mut Vec<usize>, base: &str, names: &mut Vec<String>| {
        idx.sort_by(|&a, &b| values[b].norm().total_cmp(&values[a].norm()));
        if idx.len() == 1 {
            names[idx[0]] = base.to_string();
        } else {
            for (i, &k) in idx.iter().enumerate() {
                names[k] = format!("{base}-{}", i + 1);
            }
        }
    };
    // Zero roots: each position/heading name goes once, greedily, to the unnamed zero root in
    // which that state participates most (y and ψ form a Jordan block, ẏ = Vβ + V cos γ0 ψ, so
    // the solver returns two nearly parallel vectors for them).
    type Pick = fn(&Participation) -> f64;
    let zero_names: [(&str, Pick); 4] =
        [("x-position", |p| p.x), ("altitude", |p| p.z), ("y-position", |p| p.y), ("heading", |p| p.psi)];
    let mut free: Vec<usize> = zeros.clone();
    for (name, f) in zero_names {
        if let Some(pos) = (0..free.len()).max_by(|&a, &b| f(&parts[free[a]]).total_cmp(&f(&parts[free[b]]))) {
            names[free.remove(pos)] = name.to_string();
        }
    }
    for k in free {
        names[k] = "rigid-zero".to_string();
    }
    for &k in &zeros {
        if let Some(d) = &parts[k].dominant_displacement {
            names[k] = format!("zero:{d}");
        }
    }
    number(&mut long_real_sp, "short-period", &mut names);
    number(&mut long_real_ph, "phugoid", &mut names);
    let ratio = |k: usize| parts[k].p / parts[k].r.max(1e-300);
    let roll_real = if complex_roll {
        None
    } else {
        lat_real.iter().copied().filter(|&k| roll_like(&parts[k])).max_by(|&a, &b| ratio(a).total_cmp(&ratio(b)))
    };
    if let Some(roll) = roll_real {
        names[roll] = "roll".to_string();
    } else if !complex_roll {
        if let Some(&(k, _)) = roll_in_lag.iter().max_by(|a, b| a.1.total_cmp(&b.1)) {
            // Both roots of a conjugate pair.
            let conj = values[k].conj();
            for &(j, _) in &roll_in_lag {
                if j == k || (values[j] - conj).norm() <= 1e-9 * values[k].norm() {
                    names[j] = "roll".to_string();
                }
            }
        }
    }
    {
        let rest: Vec<usize> = lat_real.iter().copied().filter(|&k| Some(k) != roll_real).collect();
        if let Some(&spiral) = rest.iter().min_by(|&&a, &&b| ratio(a).total_cmp(&ratio(b))) {
            names[spiral] = "spiral".to_string();
            let mut others: Vec<usize> = rest.into_iter().filter(|&k| k != spiral).collect();
            number(&mut others, "lateral-real", &mut names);
        }
    }
    names
}

/// Complex T⁻¹ v for a real T (two real solves).
fn solve_complex(
    lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
    v: &DVector<Complex<f64>>,
) -> DVector<Complex<f64>> {
    let re = DVector::from_iterator(v.len(), v.iter().map(|c| c.re));
    let im = DVector::from_iterator(v.len(), v.iter().map(|c| c.im));
    let sr = lu.solve(&re).unwrap_or(re);
    let si = lu.solve(&im).unwrap_or(im);
    DVector::from_fn(v.len(), |i, _| Complex::new(sr[i], si[i]))
}

/// What the namer knows of one mode of a model's state besides its name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeInfo {
    pub kind: ModeKind,
    /// Diagonal generalized mass M_ii: the mode's energy weight.
    pub generalized_mass: f64,
}

impl ModeInfo {
    /// What a mode's name alone says, for a state-space model that comes without its structure
    /// (the plant's): the unit rigid-body names ([`RIGID_MODE_NAMES`]) are rigid modes, any
    /// other an elastic one, all of unit generalized mass (the energies are then unweighted).
    pub fn from_name(name: &str) -> Self {
        let kind = if RIGID_MODE_NAMES.contains(&name) { ModeKind::Rigid } else { ModeKind::Elastic };
        ModeInfo { kind, generalized_mass: 1.0 }
    }
}

/// One mode of the state: its name, what is known of it, where ξ and ξ̇ are.
struct LayoutMode {
    name: String,
    info: ModeInfo,
    xi: Option<usize>,
    xidot: Option<usize>,
}

/// Where the namer's quantities are in a state vector, found from the state names the assembly
/// gives: modal coordinates `xi:<mode>` and `xidot:<mode>`, lag states `lag:<l>`, stability-axis
/// states ([`axes::stability_state_names`], either variant). Other states (actuators, gust
/// integrators) carry nothing the namer reads.
struct Layout {
    /// Modes in the order of their `xi:` states.
    modes: Vec<LayoutMode>,
    /// Lag states: (state index, weight w_a).
    lags: Vec<(usize, f64)>,
    /// Stability-axis states: (index in [`axes::idx`] order, state index, factor to the namer's
    /// units: β and α times V).
    stability: Vec<(usize, usize, f64)>,
    /// LU of T_A when the first six modes are the unit rigid-body modes Tx … Rz (their 12
    /// coordinates are then read in stability axes).
    t_a: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
    v: f64,
}

impl Layout {
    /// `a` is the model's A (the lag weights come from its E_s entries), `trim` the condition
    /// of its stability axes, `mode` what is known of a mode by name.
    fn new(a: &DMatrix<f64>, states: &[String], trim: &Trim, mode: impl Fn(&str) -> ModeInfo) -> Layout {
        let mut modes: Vec<LayoutMode> = Vec::new();
        let mut lag_rows = Vec::new();
        let mut stability = Vec::new();
        let stab_names = [
            axes::stability_state_names(LongVar::W, LatVar::Beta),
            axes::stability_state_names(LongVar::Alpha, LatVar::V),
        ];
        for (i, s) in states.iter().enumerate() {
            if let Some(m) = s.strip_prefix("xi:") {
                match modes.iter_mut().find(|x| x.name == m) {
                    Some(x) => x.xi = Some(i),
                    None => modes.push(LayoutMode { name: m.to_string(), info: mode(m), xi: Some(i), xidot: None }),
                }
            } else if let Some(m) = s.strip_prefix("xidot:") {
                match modes.iter_mut().find(|x| x.name == m) {
                    Some(x) => x.xidot = Some(i),
                    None => modes.push(LayoutMode { name: m.to_string(), info: mode(m), xi: None, xidot: Some(i) }),
                }
            } else if s.starts_with("lag:") {
                lag_rows.push(i);
            } else if let Some(slot) = stab_names.iter().find_map(|n| n.iter().position(|(nm, _)| *nm == s.as_str())) {
                let factor = if matches!(s.as_str(), "beta" | "alpha") { trim.v_m_s } else { 1.0 };
                stability.push((slot, i, factor));
            }
        }
        let mean_mass = if modes.is_empty() {
            1.0
        } else {
            modes.iter().map(|m| m.info.generalized_mass).sum::<f64>() / modes.len() as f64
        };
        // Lag state a: the E-weighted mean generalized mass of the modes feeding it (its row's
        // ξ̇ columns in A).
        let lags = lag_rows
            .into_iter()
            .map(|row| {
                let (mut num, mut den) = (0.0, 0.0);
                for m in &modes {
                    if let Some(j) = m.xidot {
                        let e = a[(row, j)].abs();
                        num += e * m.info.generalized_mass;
                        den += e;
                    }
                }
                (row, if den > 0.0 { num / den } else { mean_mass })
            })
            .collect();
        let unit_rigid = modes.len() >= 6
            && modes[..6]
                .iter()
                .zip(RIGID_MODE_NAMES)
                .all(|(m, n)| m.name == n && m.info.kind == ModeKind::Rigid && m.xi.is_some() && m.xidot.is_some());
        let t_a = unit_rigid.then(|| {
            axes::modal_from_stability(trim.v_m_s, trim.alpha0_rad, trim.theta0_rad, LongVar::W, LatVar::Beta).lu()
        });
        Layout { modes, lags, stability, t_a, v: trim.v_m_s }
    }

    /// The namer's reference quantities: the rigid mass and inertias are the generalized masses
    /// of Tx, Rx, Ry, Rz with the unit rigid modes, the mean generalized mass otherwise.
    fn weights(&self) -> Weights {
        let gm = |i: usize| self.modes.get(i).map_or(1.0, |m| m.info.generalized_mass);
        if self.t_a.is_some() {
            Weights { v: self.v, m: gm(0), ixx: gm(3), iyy: gm(4), izz: gm(5) }
        } else {
            let mean = if self.modes.is_empty() {
                1.0
            } else {
                self.modes.iter().map(|m| m.info.generalized_mass).sum::<f64>() / self.modes.len() as f64
            };
            Weights { v: self.v, m: mean, ixx: mean, iyy: mean, izz: mean }
        }
    }

    fn participation(&self, pair: &EigenPair) -> Participation {
        let x = &pair.vector;
        let lam = pair.value.norm();
        // |ξ| and |ξ̇| of a mode (ξ̇ = λ ξ where one of them is not a state).
        let xi = |m: &LayoutMode| {
            m.xi.map_or_else(|| m.xidot.map_or(0.0, |j| x[j].norm()) / lam.max(1e-300), |i| x[i].norm())
        };
        let xidot = |m: &LayoutMode| m.xidot.map_or_else(|| m.xi.map_or(0.0, |i| x[i].norm()) * lam, |j| x[j].norm());
        let mut z = [0.0; 12];
        for &(slot, i, factor) in &self.stability {
            z[slot] = x[i].norm() * factor;
        }
        let mut p = Participation::default();
        if let Some(lu) = &self.t_a {
            // [ξ_R; ξ̇_R] = T_A z.
            let coord = |r: usize| {
                let m = &self.modes[r % 6];
                x[if r < 6 { m.xi } else { m.xidot }.expect("unit rigid modes have both")]
            };
            let zr = solve_complex(lu, &DVector::from_fn(12, |r, _| coord(r)));
            for (slot, v) in z.iter_mut().enumerate() {
                *v = zr[slot].norm() * if slot == axes::idx::BETA { self.v } else { 1.0 };
            }
            for m in &self.modes[6..] {
                let xd = xidot(m);
                p.elastic.push((m.name.clone(), m.info.generalized_mass * xd * xd));
            }
        } else {
            // No unit rigid modes: every mode is reported by its modal energy, rigid ones as
            // `rigid:<name>`.
            let mut best = (0.0, None);
            for m in &self.modes {
                let xd = xidot(m);
                let kind = if m.info.kind == ModeKind::Rigid { "rigid" } else { "elastic" };
                p.elastic.push((format!("{kind}:{}", m.name), m.info.generalized_mass * xd * xd));
                let d = xi(m) * m.info.generalized_mass.sqrt();
                if d > best.0 {
                    best = (d, Some(m.name.clone()));
                }
            }
            // Zero roots of a stability-axis model keep their position and heading names.
            if self.stability.is_empty() {
                p.dominant_displacement = best.1;
            }
        }
        use axes::idx;
        (p.u, p.w, p.q, p.theta) = (z[idx::U], z[idx::W], z[idx::Q], z[idx::THETA]);
        (p.v, p.p, p.r, p.phi) = (z[idx::BETA], z[idx::P], z[idx::R], z[idx::PHI]);
        (p.x, p.z, p.y, p.psi) = (z[idx::X], z[idx::Z], z[idx::Y], z[idx::PSI]);
        p.lag = self.lags.iter().map(|&(i, w)| w * x[i].norm_sqr()).sum();
        p
    }
}

/// Participation of each eigenvector of an assembled model.
pub fn participations(asm: &Assembled, pairs: &[EigenPair]) -> Vec<Participation> {
    let layout = assembled_layout(asm);
    pairs.iter().map(|pair| layout.participation(pair)).collect()
}

/// Energy weights of an assembled model (rigid mass and inertia from the generalized masses).
pub fn weights(asm: &Assembled) -> Weights {
    assembled_layout(asm).weights()
}

fn assembled_layout(asm: &Assembled) -> Layout {
    let names: Vec<String> = asm.model.states.iter().map(|s| s.name.clone()).collect();
    Layout::new(&asm.model.a, &names, &asm.model.trim, |name| {
        asm.mode_names.iter().position(|m| m == name).map_or(ModeInfo::from_name(name), |i| ModeInfo {
            kind: asm.mode_kinds[i],
            generalized_mass: asm.generalized_mass[i],
        })
    })
}

/// Name every root of a state-space model from its state names: the assembly's names
/// (`xi:<mode>`, `xidot:<mode>`, `lag:<l>`, stability-axis states), with what is known of each
/// mode from `mode` (for a model without its structure: [`ModeInfo::from_name`]); `trim` gives
/// the stability axes. States of other names (actuators, gust integrators) are not read. Names
/// in the order of `pairs`; [`name_roots`] decides.
pub fn name_roots_of_states(
    a: &DMatrix<f64>,
    pairs: &[EigenPair],
    states: &[String],
    trim: &Trim,
    mode: impl Fn(&str) -> ModeInfo,
) -> Vec<String> {
    let layout = Layout::new(a, states, trim, mode);
    let parts: Vec<Participation> = pairs.iter().map(|pair| layout.participation(pair)).collect();
    let values: Vec<Complex<f64>> = pairs.iter().map(|p| p.value).collect();
    name_roots(&values, &parts, &layout.weights(), max_abs(a))
}

/// max |A_ij|: the scale of the zero-root test.
pub fn max_abs(a: &DMatrix<f64>) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Named roots of an assembled model, sorted for display (by mode name, then frequency).
pub fn named_roots(asm: &Assembled) -> Result<Vec<Root>, EigenError> {
    let pairs = eig(&asm.model.a, &format!("A ({})", asm.model.scenario))?;
    let parts = participations(asm, &pairs);
    let values: Vec<Complex<f64>> = pairs.iter().map(|p| p.value).collect();
    let names = name_roots(&values, &parts, &weights(asm), max_abs(&asm.model.a));
    let mut roots: Vec<Root> = values.iter().zip(names).map(|(&l, nm)| Root::new(l, nm)).collect();
    sort_roots(&mut roots);
    Ok(roots)
}

/// Named roots of a classical 4×4 model with the given state names
/// (`u, w, q, theta` or `beta, p, r, phi`).
pub fn named_roots_classical(a: &DMatrix<f64>, states: &[&str; 4], w: &Weights) -> Result<Vec<Root>, EigenError> {
    let pairs = eig(a, &format!("classical ({})", states.join(", ")))?;
    let values: Vec<Complex<f64>> = pairs.iter().map(|p| p.value).collect();
    let parts: Vec<Participation> = pairs
        .iter()
        .map(|pair| {
            let a = |i: usize| pair.vector[i].norm();
            let mut p = Participation::default();
            if states[0] == "u" {
                (p.u, p.w, p.q, p.theta) = (a(0), a(1), a(2), a(3));
            } else {
                (p.v, p.p, p.r, p.phi) = (a(0) * w.v, a(1), a(2), a(3));
            }
            p
        })
        .collect();
    let names = name_roots(&values, &parts, w, max_abs(a));
    let mut roots: Vec<Root> = values.iter().zip(names).map(|(&l, nm)| Root::new(l, nm)).collect();
    sort_roots(&mut roots);
    Ok(roots)
}

/// Display order: flight modes in the paper's order, then elastic, lag, zero roots; within a
/// name by decreasing frequency; conjugates with positive imaginary part first.
pub fn sort_roots(roots: &mut [Root]) {
    fn rank(m: &str) -> usize {
        const ORDER: [&str; 6] = ["short-period", "phugoid", "roll", "spiral", "dutch-roll", "lateral-real"];
        if let Some(i) = ORDER.iter().position(|o| m.starts_with(o)) {
            return i;
        }
        if m.starts_with("elastic") {
            6
        } else if m == "lag" {
            7
        } else {
            8
        }
    }
    roots.sort_by(|a, b| {
        rank(&a.mode)
            .cmp(&rank(&b.mode))
            .then(a.mode.cmp(&b.mode))
            .then(b.wn.total_cmp(&a.wn))
            .then(b.im.total_cmp(&a.im))
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: Weights = Weights { v: 50.0, m: 1000.0, ixx: 1500.0, iyy: 2000.0, izz: 3000.0 };

    /// A lateral real root λ with bank φ = 1: p = λφ, yaw rate r, sideslip v (m/s).
    fn lateral(lambda: f64, r: f64, v: f64) -> Participation {
        Participation { p: lambda.abs(), phi: 1.0, r, v, psi: r / lambda.abs().max(1e-3), ..Default::default() }
    }

    fn real(x: f64) -> Complex<f64> {
        Complex::new(x, 0.0)
    }

    #[test]
    fn rigid_roll_and_spiral() {
        // Roll subsidence: p = 15 φ, r small. Spiral: p = 0.03 φ, r ≈ gφ/V = 0.196 φ.
        let parts = [lateral(-15.0, 0.5, 0.1), lateral(0.03, 0.196, 0.2)];
        let names = name_roots(&[real(-15.0), real(0.03)], &parts, &W, 20.0);
        assert_eq!(names, ["roll", "spiral"]);
    }

    #[test]
    fn a_lone_slow_real_lateral_root_is_the_spiral() {
        let names = name_roots(&[real(0.03)], &[lateral(0.03, 0.196, 0.2)], &W, 20.0);
        assert_eq!(names, ["spiral"]);
    }

    #[test]
    fn a_roll_subsidence_among_the_lag_roots_is_the_roll() {
        // Two lag roots near −16: one carries the roll (roll-like kinetic part), the other the
        // pitch (longitudinal kinetic part); both have lag-state energy far above kinetic.
        let mut roll = lateral(-15.4, 0.5, 0.1);
        roll.lag = 1e4 * W.ixx * roll.p * roll.p / (15.4f64 * 15.4);
        let mut pitch = Participation { q: 1.0, w: 0.1, theta: 0.06, ..Default::default() };
        pitch.lag = 1e6;
        let mut weak = lateral(-16.6, 0.4, 0.1);
        weak.p = 1.0;
        weak.lag = 1e8;
        let spiral = lateral(0.03, 0.196, 0.2);
        let names =
            name_roots(&[real(-15.4), real(-16.5), real(-16.6), real(0.03)], &[roll, pitch, weak, spiral], &W, 20.0);
        assert_eq!(names, ["roll", "lag", "lag", "spiral"]);
    }

    #[test]
    fn a_complex_roll_among_the_lag_roots_names_both_conjugates() {
        let mut roll = lateral(-16.7, 0.5, 0.1);
        roll.p = 17.2;
        roll.lag = 1e6;
        let spiral = lateral(0.03, 0.196, 0.2);
        let l = Complex::new(-16.7, 4.4);
        let names = name_roots(&[l, l.conj(), real(0.03)], &[roll.clone(), roll, spiral], &W, 20.0);
        assert_eq!(names, ["roll", "roll", "spiral"]);
    }

    #[test]
    fn a_roll_root_outside_the_lags_keeps_the_lag_roots_lag() {
        let mut lagged = lateral(-16.6, 0.5, 0.1);
        lagged.lag = 1e8;
        let parts = [lateral(-15.0, 0.5, 0.1), lagged, lateral(0.03, 0.196, 0.2)];
        let names = name_roots(&[real(-15.0), real(-16.6), real(0.03)], &parts, &W, 20.0);
        assert_eq!(names, ["roll", "lag", "spiral"]);
    }
}
