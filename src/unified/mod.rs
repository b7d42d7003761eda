//! The unified aeroelastic / flight-dynamic state space (paper Secs. II and IV, Eqs. 5–7, 25,
//! Table 1).
//!
//! Equation of motion in the internal sign (see [`crate::conventions`]):
//!
//! ```text
//! M ξ̈ + C ξ̇ + K ξ + M_c δ̈ = q [A0 ξ + A1 (b/V) ξ̇ + A2 (b/V)² ξ̈ + D x_a]
//!                           + q [A0c δ + A1c (b/V) δ̇ + A2c (b/V)² δ̈]
//! ẋ_a = (V/b) R x_a + E_s ξ̇ + E_c δ̇
//! ```
//!
//! so with M̄ = M − q (b/V)² A2, K̄ = K − q A0, C̄ = C − q (b/V) A1 and x = [ξ, ξ̇, x_a],
//! u = [δ, δ̇, δ̈]:
//!
//! ```text
//! A = [ 0        I         0        ]     B = [ 0          0                0                     ]
//!     [ −M̄⁻¹K̄   −M̄⁻¹C̄    q M̄⁻¹D    ]         [ q M̄⁻¹A0c   q(b/V) M̄⁻¹A1c    M̄⁻¹(q(b/V)²A2c − M_c)  ]
//!     [ 0        E_s       (V/b)R   ]         [ 0          E_c              0                     ]
//! ```
//!
//! The module knows nothing about files, clocks or transports.

pub mod aeroelastic;
pub mod derivatives;
pub mod thrust;
pub mod trim;

use nalgebra::{DMatrix, DVector};
use thiserror::Error;

use crate::axes::{self, LatVar, LongVar};
use crate::model::{Case, ModeKind};
pub use crate::model::{SensorShape, Structure};
use crate::statespace::{ContinuousModel, Signal, Trim};

/// The scenarios of the paper's Table 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// Rigid modes only, quasi-steady aerodynamics (E = R = D = 0).
    FlightDynamics,
    /// Rigid modes only, with aerodynamic lags.
    FullFrequency,
    /// Rigid + elastic modes, quasi-steady aerodynamics.
    QuasiSteadyAeroelastic,
    /// Rigid + elastic modes with aerodynamic lags.
    Aeroelastic,
}

impl Scenario {
    pub const ALL: [Scenario; 4] =
        [Scenario::FlightDynamics, Scenario::FullFrequency, Scenario::QuasiSteadyAeroelastic, Scenario::Aeroelastic];

    pub fn name(self) -> &'static str {
        match self {
            Scenario::FlightDynamics => "flight-dynamics",
            Scenario::FullFrequency => "full-frequency",
            Scenario::QuasiSteadyAeroelastic => "quasi-steady-aeroelastic",
            Scenario::Aeroelastic => "aeroelastic",
        }
    }
    pub fn parse(s: &str) -> Option<Scenario> {
        Scenario::ALL.into_iter().find(|x| x.name() == s)
    }
    pub fn has_lags(self) -> bool {
        matches!(self, Scenario::FullFrequency | Scenario::Aeroelastic)
    }
    pub fn has_elastic(self) -> bool {
        matches!(self, Scenario::QuasiSteadyAeroelastic | Scenario::Aeroelastic)
    }
}

/// Aerodynamic matrices in RFA form, split into structural (ξ) and input-channel columns: the
/// control surfaces (δ), then the gust axes ([`gusts`](Self::gusts), gust angle g), which enter
/// exactly as controls do (value, rate and acceleration columns; A2 of a gust column is 0, so its
/// acceleration column is zero).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AeroMatrices {
    /// The gust axes of the last `gusts.len()` channel columns.
    pub gusts: Vec<crate::model::GustAxis>,
    #[serde(with = "crate::statespace::rows")]
    pub a0: DMatrix<f64>,
    #[serde(with = "crate::statespace::rows")]
    pub a1: DMatrix<f64>,
    #[serde(with = "crate::statespace::rows")]
    pub a2: DMatrix<f64>,
    #[serde(with = "crate::statespace::rows")]
    pub a0c: DMatrix<f64>,
    #[serde(with = "crate::statespace::rows")]
    pub a1c: DMatrix<f64>,
    #[serde(with = "crate::statespace::rows")]
    pub a2c: DMatrix<f64>,
    /// n × n_a
    #[serde(with = "crate::statespace::rows")]
    pub d: DMatrix<f64>,
    /// n_a lag roots (nondimensional, negative)
    #[serde(with = "crate::statespace::vector")]
    pub r: DVector<f64>,
    /// n_a × n
    #[serde(with = "crate::statespace::rows")]
    pub e_s: DMatrix<f64>,
    /// n_a × n_c
    #[serde(with = "crate::statespace::rows")]
    pub e_c: DMatrix<f64>,
}

impl AeroMatrices {
    /// Quasi-steady aerodynamics (no lags) of the given size.
    pub fn zeros(n: usize, nc: usize) -> Self {
        AeroMatrices {
            gusts: Vec::new(),
            a0: DMatrix::zeros(n, n),
            a1: DMatrix::zeros(n, n),
            a2: DMatrix::zeros(n, n),
            a0c: DMatrix::zeros(n, nc),
            a1c: DMatrix::zeros(n, nc),
            a2c: DMatrix::zeros(n, nc),
            d: DMatrix::zeros(n, 0),
            r: DVector::zeros(0),
            e_s: DMatrix::zeros(0, n),
            e_c: DMatrix::zeros(0, nc),
        }
    }
    pub fn n_lag(&self) -> usize {
        self.r.len()
    }
    /// Drop the lag terms (quasi-steady scenarios of Table 1).
    pub fn without_lags(&self) -> Self {
        let (n, nc) = (self.a0.nrows(), self.a0c.ncols());
        AeroMatrices {
            d: DMatrix::zeros(n, 0),
            r: DVector::zeros(0),
            e_s: DMatrix::zeros(0, n),
            e_c: DMatrix::zeros(0, nc),
            ..self.clone()
        }
    }
    /// Low-frequency contributions of the lag terms: D (pI − R)⁻¹ E p = L1 p + L2 p² + O(p³) with
    /// L1 = D(−R)⁻¹E and L2 = −D(−R)⁻²E. Returned as (L1 over ξ, L1 over δ, L2 over ξ, L2 over δ).
    /// The series converges only for |p| below the smallest lag root.
    pub fn lag_taylor(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let na = self.n_lag();
        let g1 = DMatrix::from_diagonal(&DVector::from_fn(na, |a, _| -1.0 / self.r[a]));
        let g2 = DMatrix::from_diagonal(&DVector::from_fn(na, |a, _| -1.0 / (self.r[a] * self.r[a])));
        (&self.d * &g1 * &self.e_s, &self.d * &g1 * &self.e_c, &self.d * &g2 * &self.e_s, &self.d * &g2 * &self.e_c)
    }

    /// Rigid-body invariance of the non-rigid rows (ZAERO's RBRED idea): aerodynamic forces on
    /// the elastic modes must not depend on the position of the aircraft (x, y, z) nor on its
    /// heading. With unit rigid modes this means zero A0 columns for Tx, Ty, Tz and, for the
    /// heading mode (ψ = 1: φ_b = −sin θ0, ψ_b = cos θ0, ẏ = V cos γ0),
    /// −sin θ0 A0[:,Rx] + cos θ0 A0[:,Rz] + b cos γ0 (A1 + L1)[:,Ty] = 0,
    /// which is imposed on the Rz column. Panel data satisfy these only approximately (e.g. the
    /// DLM onflow along body x ignores α0), and the residue shows up as spurious non-zero
    /// rigid-body roots. Returns the largest change relative to the largest |A0| of each row.
    pub fn enforce_rigid_invariance(&mut self, theta0: f64, gamma0: f64, b: f64) -> f64 {
        let n = self.a0.nrows();
        let (l1s, _, _, _) = self.lag_taylor();
        let (st, ct) = theta0.sin_cos();
        let cg = gamma0.cos();
        let mut worst = 0.0f64;
        for i in 6..n {
            let scale = (0..n).fold(0.0f64, |m, j| m.max(self.a0[(i, j)].abs())).max(f64::MIN_POSITIVE);
            let mut change = 0.0f64;
            for j in 0..3 {
                change = change.max(self.a0[(i, j)].abs());
                self.a0[(i, j)] = 0.0;
            }
            // b cos γ0 · (A1 + L1)[i, Ty] in RFA units: the ẏ column enters as A1 (b/V) ẏ, ẏ = V cos γ0.
            let slope_ty = self.a1[(i, 1)] + if self.n_lag() > 0 { l1s[(i, 1)] } else { 0.0 };
            let new_rz = (st * self.a0[(i, 3)] - b * cg * slope_ty) / ct;
            change = change.max((new_rz - self.a0[(i, 5)]).abs());
            self.a0[(i, 5)] = new_rz;
            worst = worst.max(change / scale);
        }
        worst
    }

    /// Replace the rigid-row partitions (rows 0..6 on rigid columns 0..6 and on all control
    /// columns) with the derivative-based ones (paper Sec. IV).
    pub fn substitute_rigid(&mut self, rigid: &derivatives::RigidAero) {
        for i in 0..6 {
            for j in 0..6 {
                self.a0[(i, j)] = rigid.a0[(i, j)];
                self.a1[(i, j)] = rigid.a1[(i, j)];
                self.a2[(i, j)] = rigid.a2[(i, j)];
            }
            for j in 0..self.a0c.ncols() {
                self.a0c[(i, j)] = rigid.a0c[(i, j)];
                self.a1c[(i, j)] = rigid.a1c[(i, j)];
                self.a2c[(i, j)] = rigid.a2c[(i, j)];
            }
        }
        // With lag terms present, the rigid rows' A1 is offset by the lags' low-frequency slope
        // L1 (see `lag_taylor`), so that A0 + A1 p + lags = derivative model + O(p²): the
        // measured static and rate derivatives hold exactly as k → 0, and the heading and
        // translation invariances they encode survive the lags. A2 is not offset: L2 grows as
        // 1/γ² and would put a large apparent mass on the rigid rows at high frequency.
        if self.n_lag() > 0 {
            let (l1s, l1c, _, _) = self.lag_taylor();
            for i in 0..6 {
                for j in 0..6 {
                    self.a1[(i, j)] -= l1s[(i, j)];
                }
                for j in 0..self.a0c.ncols() {
                    self.a1c[(i, j)] -= l1c[(i, j)];
                }
            }
        }
    }
}

#[derive(Debug, Error)]
pub enum AssemblyError {
    #[error("case '{case}': {what}")]
    Unsupported { case: String, what: String },
    #[error("case '{case}': the aerodynamically loaded mass matrix M - q (b/V)^2 A2 is singular")]
    SingularMass { case: String },
    #[error("case '{case}': dimension mismatch: {what}")]
    Dimension { case: String, what: String },
}

/// Flight condition scalars the assembly needs.
#[derive(Debug, Clone, Copy)]
pub struct AssemblyPoint {
    pub q: f64,
    pub v: f64,
    /// RFA semi-chord.
    pub b: f64,
}

/// The modal-state A, B of the module doc.
pub fn modal_state_space(
    s: &Structure,
    aero: &AeroMatrices,
    pt: AssemblyPoint,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let n = s.m.nrows();
    let nc = s.m_c.ncols();
    let na = aero.n_lag();
    let (q, vb) = (pt.q, pt.v / pt.b);
    let bv = 1.0 / vb;
    let mbar = &s.m - &aero.a2 * (q * bv * bv);
    let kbar = &s.k - &aero.a0 * q;
    let cbar = &s.c - &aero.a1 * (q * bv);
    let lu = mbar.lu();
    let solve = |rhs: &DMatrix<f64>| -> Option<DMatrix<f64>> {
        if rhs.ncols() == 0 {
            return Some(DMatrix::zeros(n, 0));
        }
        lu.solve(rhs)
    };
    let mk = solve(&kbar)?;
    let mcv = solve(&cbar)?;
    let md = solve(&(&aero.d * q))?;
    let b0 = solve(&(&aero.a0c * q))?;
    let b1 = solve(&(&aero.a1c * (q * bv)))?;
    let b2 = solve(&(&aero.a2c * (q * bv * bv) - &s.m_c))?;
    if !(mk.iter().chain(mcv.iter()).all(|x| x.is_finite())) {
        return None;
    }
    let ns = 2 * n + na;
    let mut a = DMatrix::zeros(ns, ns);
    let mut b = DMatrix::zeros(ns, 3 * nc);
    for i in 0..n {
        a[(i, n + i)] = 1.0;
    }
    a.view_mut((n, 0), (n, n)).copy_from(&(-mk));
    a.view_mut((n, n), (n, n)).copy_from(&(-mcv));
    if na > 0 {
        a.view_mut((n, 2 * n), (n, na)).copy_from(&md);
        a.view_mut((2 * n, n), (na, n)).copy_from(&aero.e_s);
        for l in 0..na {
            a[(2 * n + l, 2 * n + l)] = vb * aero.r[l];
        }
        b.view_mut((2 * n, nc), (na, nc)).copy_from(&aero.e_c);
    }
    b.view_mut((n, 0), (n, nc)).copy_from(&b0);
    b.view_mut((n, nc), (n, nc)).copy_from(&b1);
    b.view_mut((n, 2 * nc), (n, nc)).copy_from(&b2);
    Some((a, b))
}

/// Rigid-body structure of a derivatives-only case: M = diag(m, m, m, inertia tensor), C = K = 0.
pub fn rigid_structure(case: &Case) -> Option<Structure> {
    let m = case.mass.as_ref()?;
    let nc = case.surfaces.len();
    let mut mm = DMatrix::zeros(6, 6);
    for i in 0..3 {
        mm[(i, i)] = m.m;
    }
    mm[(3, 3)] = m.ixx;
    mm[(4, 4)] = m.iyy;
    mm[(5, 5)] = m.izz;
    mm[(3, 5)] = -m.ixz;
    mm[(5, 3)] = -m.ixz;
    Some(Structure {
        m: mm,
        c: DMatrix::zeros(6, 6),
        k: DMatrix::zeros(6, 6),
        m_c: DMatrix::zeros(6, nc),
        sensors: Vec::new(),
    })
}

/// A model assembled for a scenario, in modal coordinates, with what analysis needs.
#[derive(Debug, Clone)]
pub struct Assembled {
    pub model: ContinuousModel,
    /// Names of the modes in the state (ξ order).
    pub mode_names: Vec<String>,
    pub mode_kinds: Vec<ModeKind>,
    pub n_lag: usize,
    /// T (n_states × n_states): x_modal = T x_stab, when the first six modes are unit rigid modes.
    pub modal_from_stability: Option<DMatrix<f64>>,
    /// Names of the stability-axis state (when T exists).
    pub stability_states: Vec<Signal>,
    /// Diagonal generalized masses (for energy-based mode naming).
    pub generalized_mass: Vec<f64>,
}

/// Build the [`Assembled`] model from structure and aerodynamics already reduced to the
/// chosen modes.
pub fn build(
    case: &Case,
    scenario: Scenario,
    mode_idx: &[usize],
    s: &Structure,
    aero: &AeroMatrices,
) -> Result<Assembled, AssemblyError> {
    build_at(case, &case.flight, case.derivatives.as_ref(), scenario, mode_idx, s, aero)
}

/// As [`build`], at another flight condition (V, ρ, trim) than the case's: flutter sweeps,
/// a plant moving through its envelope. `d` are the derivatives at `fc`'s trim (the trim drag
/// sets the engine's trim throttle). For a case with an engine, `s` and `aero` carry its
/// channel already ([`thrust::with_engine`] at `fc`'s dynamic pressure).
pub fn build_at(
    case: &Case,
    fc: &crate::model::FlightCondition,
    d: Option<&crate::model::Derivatives>,
    scenario: Scenario,
    mode_idx: &[usize],
    s: &Structure,
    aero: &AeroMatrices,
) -> Result<Assembled, AssemblyError> {
    let pt = AssemblyPoint { q: fc.q(), v: fc.v, b: case.reference.b_semichord };
    let n = mode_idx.len();
    if s.m.nrows() != n || aero.a0.nrows() != n {
        return Err(AssemblyError::Dimension {
            case: case.name.clone(),
            what: format!(
                "{} selected modes, M is {}x{}, A0 is {}x{}",
                n,
                s.m.nrows(),
                s.m.ncols(),
                aero.a0.nrows(),
                aero.a0.ncols()
            ),
        });
    }
    let na = aero.n_lag();
    let ns_surfaces = case.surfaces.len();
    let ng = aero.gusts.len();
    // The channels: the surfaces, the engine's throttle (its columns placed by
    // `thrust::with_engine`), the gust axes.
    let channels = case.channels();
    let nc = channels.len();
    let nch = nc + ng;
    if s.m_c.ncols() != nch || aero.a0c.ncols() != nch {
        return Err(AssemblyError::Dimension {
            case: case.name.clone(),
            what: format!(
                "{ns_surfaces} surfaces{} and {ng} gust axes, but M_c has {} and A0c {} columns",
                if case.thrust.is_some() { ", the throttle" } else { "" },
                s.m_c.ncols(),
                aero.a0c.ncols()
            ),
        });
    }
    let mode_names: Vec<String> = mode_idx.iter().map(|&i| case.modes[i].name.clone()).collect();
    let mode_kinds: Vec<ModeKind> = mode_idx.iter().map(|&i| case.modes[i].kind).collect();
    let generalized_mass: Vec<f64> = (0..n).map(|i| s.m[(i, i)]).collect();
    let unit_rigid = case.selects_unit_rigid(mode_idx);
    let thrust_input = match (&case.thrust, d.or(case.derivatives.as_ref()), &case.mass, case.reference.s) {
        (Some(t), Some(d), Some(m), Some(s_ref)) => Some(crate::statespace::ThrustInput {
            max_n: t.max_n,
            lag_s: t.lag_s,
            trim_throttle: t.trim_throttle(fc, s_ref, d.cd0, m.m),
        }),
        (Some(_), ..) => {
            return Err(AssemblyError::Unsupported {
                case: case.name.clone(),
                what: "an engine needs the derivatives and [mass] (its trim throttle balances the trim drag)".into(),
            })
        }
        _ => None,
    };
    let (a, b) =
        modal_state_space(s, aero, pt).ok_or_else(|| AssemblyError::SingularMass { case: case.name.clone() })?;
    let ns = 2 * n + na;

    let mut states = Vec::with_capacity(ns);
    for (nm, &i) in mode_names.iter().zip(mode_idx) {
        states.push(Signal::new(format!("xi:{nm}"), mode_unit(case, i)));
    }
    for (nm, &i) in mode_names.iter().zip(mode_idx) {
        states.push(Signal::new(format!("xidot:{nm}"), format!("{}/s", mode_unit(case, i))));
    }
    for l in 0..na {
        states.push(Signal::new(format!("lag:{l}"), "1"));
    }
    let mut inputs = Vec::with_capacity(3 * nch);
    let gust_names: Vec<String> = aero.gusts.iter().map(|g| g.name().to_string()).collect();
    for (suffix, unit, throttle_unit) in
        [("delta", "rad", "1"), ("deltadot", "rad/s", "1/s"), ("deltaddot", "rad/s^2", "1/s^2")]
    {
        for (k, sname) in channels.iter().enumerate() {
            let unit = if k < ns_surfaces { unit } else { throttle_unit };
            inputs.push(Signal::new(format!("{suffix}:{sname}"), unit));
        }
        for gname in &gust_names {
            inputs.push(Signal::new(format!("{suffix}:{gname}"), unit));
        }
    }

    // Outputs: stability-axis states through T_A⁻¹, then elastic coordinates and rates.
    let mut outputs = Vec::new();
    let mut c_rows: Vec<DVector<f64>> = Vec::new();
    let mut t_full = None;
    let mut stability_states = Vec::new();
    if unit_rigid {
        let t_a = axes::modal_from_stability(fc.v, fc.alpha0_rad, fc.theta0_rad, LongVar::W, LatVar::Beta);
        let t_a_inv = t_a
            .clone()
            .try_inverse()
            .ok_or_else(|| AssemblyError::Unsupported { case: case.name.clone(), what: "T_A is singular".into() })?;
        let names = axes::stability_state_names(LongVar::W, LatVar::Beta);
        for (k, (nm, unit)) in names.iter().take(8).enumerate() {
            let mut row = DVector::zeros(ns);
            for r in 0..12 {
                let col = if r < 6 { r } else { n + r - 6 };
                row[col] = t_a_inv[(k, r)];
            }
            outputs.push(Signal::new(*nm, *unit));
            c_rows.push(row);
        }
        let tf = axes::full_modal_from_stability(&t_a, n, na);
        stability_states.extend(names.iter().map(|(nm, u)| Signal::new(*nm, *u)));
        for st in states.iter().skip(6).take(n - 6) {
            stability_states.push(st.clone());
        }
        for st in states.iter().skip(n + 6).take(n - 6) {
            stability_states.push(st.clone());
        }
        for st in states.iter().skip(2 * n) {
            stability_states.push(st.clone());
        }
        t_full = Some(tf);
    }
    // Modal outputs under the protocol's names (`eta_<j>`, `eta_dot_<j>`, j = 1-based position
    // among the modal outputs), labelled with the case's mode name.
    let modal: Vec<(usize, usize)> =
        mode_idx.iter().copied().enumerate().filter(|&(k, _)| !(unit_rigid && k < 6)).collect();
    for (j, &(k, i)) in modal.iter().enumerate() {
        let mut row = DVector::zeros(ns);
        row[k] = 1.0;
        let name = aeroplant_proto::outputs::modal_coordinate(j + 1);
        outputs.push(Signal::labelled(name, mode_unit(case, i), &case.modes[i].name));
        c_rows.push(row);
    }
    for (j, &(k, i)) in modal.iter().enumerate() {
        let mut row = DVector::zeros(ns);
        row[n + k] = 1.0;
        let name = aeroplant_proto::outputs::modal_rate(j + 1);
        outputs.push(Signal::labelled(name, format!("{}/s", mode_unit(case, i)), &case.modes[i].name));
        c_rows.push(row);
    }
    let mut c = DMatrix::from_fn(c_rows.len(), ns, |i, j| c_rows[i][j]);
    let mut d = DMatrix::zeros(c_rows.len(), 3 * nch);
    let n_sensor_outputs = if s.sensors.is_empty() {
        0
    } else {
        let (cs, ds, names) = sensor_outputs(s, &mode_kinds, &a, &b, fc);
        c = stack(&c, &cs);
        d = stack(&d, &ds);
        outputs.extend(names);
        cs.nrows()
    };
    let model = ContinuousModel {
        a,
        b,
        c,
        d,
        states,
        inputs,
        outputs,
        surfaces: channels,
        gusts: gust_names,
        n_sensor_outputs,
        scenario: scenario.name().to_string(),
        trim: Trim {
            v_m_s: fc.v,
            rho_kg_m3: fc.rho,
            q_pa: fc.q(),
            mach: fc.mach,
            alpha0_rad: fc.alpha0_rad,
            theta0_rad: fc.theta0_rad,
            g_m_s2: fc.g,
        },
        thrust: thrust_input,
    };
    Ok(Assembled {
        model,
        mode_names,
        mode_kinds,
        n_lag: na,
        modal_from_stability: t_full,
        stability_states,
        generalized_mass,
    })
}

fn stack(top: &DMatrix<f64>, bottom: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(top.nrows() + bottom.nrows(), top.ncols());
    m.view_mut((0, 0), top.shape()).copy_from(top);
    m.view_mut((top.nrows(), 0), bottom.shape()).copy_from(bottom);
    m
}

/// The sensor output rows (C, D and names) over the modal state x = [ξ, ξ̇, x_a] and the inputs:
///
/// * specific force f = PHS_t ξ̈ + φ_s × g0, with ξ̈ taken from the state equation (rows n..2n
///   of A and B, hence D ≠ 0 wherever an input reaches ξ̈: the surfaces' δ̈ and the
///   aerodynamic feedthrough of δ, δ̇ and the gust), φ_s = PHS_r ξ the rotation of the sensor's
///   axes (rigid and elastic) and g0 = g (−sin θ0, 0, cos θ0) the trim gravity in body axes:
///   an accelerometer reads R_sᵀ(a − g); linearised about its trim reading −g0 that is
///   a + φ_s × g0. PHS_t's rigid columns carry the c.g. acceleration and ω̇ × r.
/// * angular rate ω_s = PHS_r ξ̇ (rigid-body rates plus elastic rotation rates);
/// * elastic displacement PHS_t,e ξ_e (elastic columns only).
fn sensor_outputs(
    s: &Structure,
    kinds: &[ModeKind],
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    fc: &crate::model::FlightCondition,
) -> (DMatrix<f64>, DMatrix<f64>, Vec<Signal>) {
    let n = s.m.nrows();
    let (ns, nu) = (a.ncols(), b.ncols());
    let rows = 9 * s.sensors.len();
    let mut c = DMatrix::zeros(rows, ns);
    let mut d = DMatrix::zeros(rows, nu);
    let mut names = Vec::with_capacity(rows);
    let acc_a = a.rows(n, n);
    let acc_b = b.rows(n, n);
    let (st, ct) = fc.theta0_rad.sin_cos();
    let g0 = nalgebra::Vector3::new(-fc.g * st, 0.0, fc.g * ct);
    // φ × g0 = −[g0]× φ
    let g0x = nalgebra::Matrix3::new(0.0, -g0[2], g0[1], g0[2], 0.0, -g0[0], -g0[1], g0[0], 0.0);
    for (k, sen) in s.sensors.iter().enumerate() {
        let r0 = 9 * k;
        let pt = sen.phs.rows(0, 3);
        let pr = sen.phs.rows(3, 3);
        let fc_rows = pt * acc_a;
        let fd_rows = pt * acc_b;
        let grav = -(g0x * pr);
        for i in 0..3 {
            for j in 0..ns {
                c[(r0 + i, j)] = fc_rows[(i, j)];
            }
            for j in 0..n {
                c[(r0 + i, j)] += grav[(i, j)];
                c[(r0 + 3 + i, n + j)] = pr[(i, j)];
                if kinds[j] == ModeKind::Elastic {
                    c[(r0 + 6 + i, j)] = pt[(i, j)];
                }
            }
            for j in 0..nu {
                d[(r0 + i, j)] = fd_rows[(i, j)];
            }
        }
        for (q, unit, meaning) in aeroplant_proto::outputs::SENSOR {
            names.push(Signal::labelled(aeroplant_proto::outputs::sensor(&sen.name, q), unit, meaning));
        }
    }
    (c, d, names)
}

fn mode_unit(case: &Case, i: usize) -> &'static str {
    match case.modes[i].name.as_str() {
        "Tx" | "Ty" | "Tz" => "m",
        "Rx" | "Ry" | "Rz" => "rad",
        _ => "1",
    }
}

/// Assemble a derivatives-only (or any case's rigid-only quasi-steady) flight-dynamics model:
/// the six unit rigid modes with derivative aerodynamics (Table 1, first row).
pub fn assemble_flight_dynamics(case: &Case) -> Result<Assembled, AssemblyError> {
    let unsupported = |what: &str| AssemblyError::Unsupported { case: case.name.clone(), what: what.to_string() };
    if !case.has_unit_rigid_modes() {
        return Err(unsupported("flight dynamics needs the six unit rigid-body modes Tx, Ty, Tz, Rx, Ry, Rz first"));
    }
    let d = case.derivatives.as_ref().ok_or_else(|| unsupported("flight dynamics needs derivatives.toml"))?;
    let mass = case.mass.as_ref().ok_or_else(|| unsupported("flight dynamics needs [mass]"))?;
    let s = rigid_structure(case).ok_or_else(|| unsupported("flight dynamics needs [mass]"))?;
    let rigid = derivatives::rigid_aero(d, &case.flight, &case.reference, mass);
    let mut aero = AeroMatrices::zeros(6, case.surfaces.len());
    aero.substitute_rigid(&rigid);
    let idx = [0, 1, 2, 3, 4, 5];
    match thrust::with_engine(case, case.flight.q(), &idx, &s, &aero) {
        Some((s, aero)) => build(case, Scenario::FlightDynamics, &idx, &s, &aero),
        None => build(case, Scenario::FlightDynamics, &idx, &s, &aero),
    }
}

/// Assemble a scenario. Without aero tables only `flight-dynamics` is available; the RFA
/// path adds the others.
pub fn assemble(case: &Case, scenario: Scenario) -> Result<Assembled, AssemblyError> {
    match scenario {
        Scenario::FlightDynamics => assemble_flight_dynamics(case),
        other => Err(AssemblyError::Unsupported {
            case: case.name.clone(),
            what: format!(
                "scenario '{}' needs the RFA of the tabulated aerodynamics, which is not available yet",
                other.name()
            ),
        }),
    }
}
