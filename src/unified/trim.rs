//! The trim of a case at another flight condition, from its own derivatives.
//!
//! The case's trim (V_c, ρ_c, α0_c, θ0_c, the derivatives' CL0, CD0, Cm0) is the reference. At a
//! condition of dynamic pressure q, steady flight on the same flight path (γ0 = θ0_c − α0_c)
//! needs the same lift, so the lift coefficient is
//!
//! ```text
//! CL0(q) = CL0_c · q_c / q,            ΔCL = CL0(q) − CL0_c
//! ```
//!
//! (the weight the case's own trim carries; using CL0_c q_c rather than m g cos γ0 keeps a case
//! whose numbers are rounded consistent with itself). The increment is taken by the angle of
//! attack and the pitch-trim surfaces, with the pitching moment held at the case's own trim
//! (Cm0_c, the reference: trimmed) and no side force, rolling or yawing moment:
//!
//! ```text
//! CL_α Δα + CL_δ Δδ = ΔCL,     Cm_α Δα + Cm_δ Δδ = 0,     [CY_δ; Cl_δ; Cn_δ] Δδ = 0
//! ```
//!
//! The pitch-trim surfaces are those whose |Cm_δ| is at least half the largest (the elevator,
//! both ruddervators of a V-tail; not the ailerons). Their deflections are restricted to the
//! null space N of the lateral rows (symmetric deflection of a left/right pair), δ = N t, and
//! the minimum-norm t solves the two longitudinal equations: with g = CL_δ N, h = Cm_δ N and
//! w = h − (Cm_α/CL_α) g, t = −(Cm_α/CL_α) wᵀ/‖w‖² ΔCL and Δα = (ΔCL − g t)/CL_α. Everything is
//! linear in ΔCL, so the law is stored per unit ΔCL and evaluated at run time without
//! allocation. The drag coefficient follows the derivatives: CD0 = CD0_c + CD_α Δα + CD_δ Δδ;
//! θ0 = θ0_c + Δα. Without surfaces that trim pitch, Δα = ΔCL/CL_α and the pitching moment is
//! left unbalanced (stated in [`TrimLaw::method`]). A case without derivatives (its rigid rows
//! from panel data, or no rigid modes) keeps its trim attitude; only V and ρ move.
//!
//! The trim enters the linear model through the derivative substitution (CL0, CD0 in the X/Z
//! rows, α0 in the stability axes, θ0 in gravity) and the published totals. The static elastic
//! deformation at trim is not part of the perturbation model and is not computed.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::model::{Case, Derivatives, Thrust};

/// Surfaces whose |Cm_δ| is at least this fraction of the largest trim pitch.
pub const PITCH_TRIM_FRACTION: f64 = 0.5;

/// The trim as a function of dynamic pressure (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrimLaw {
    pub q_case_pa: f64,
    pub alpha0_case_rad: f64,
    pub theta0_case_rad: f64,
    /// CL0, CD0 of the case's trim (None without derivatives: the attitude stays).
    pub cl0_case: Option<f64>,
    pub cd0_case: f64,
    /// Δα per unit ΔCL, rad.
    pub alpha_per_cl: f64,
    /// ΔCD per unit ΔCL.
    pub cd_per_cl: f64,
    /// Δδ per unit ΔCL, rad, one per surface of the case.
    pub delta_per_cl: Vec<f64>,
    /// Names of the pitch-trim surfaces.
    pub pitch_surfaces: Vec<String>,
    /// How the trim is made, one line.
    pub method: String,
    /// The engine's trim throttle, when the case has an engine (see [`ThrottleLaw`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throttle: Option<ThrottleLaw>,
}

/// The trim throttle at any condition: [`Thrust::trim_throttle`] with the trim's α0 and CD0 at
/// that dynamic pressure (the flight path, hence γ0, stays the case's). Its trim deflection is
/// the throttle minus the case's own trim throttle, after the surfaces' in
/// [`Trim::delta_rad`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThrottleLaw {
    pub thrust: Thrust,
    pub s_ref_m2: f64,
    pub mass_kg: f64,
    pub g_m_s2: f64,
    pub gamma0_rad: f64,
    /// The trim throttle at the case's own condition.
    pub throttle_case: f64,
}

impl ThrottleLaw {
    /// The trim throttle at dynamic pressure `q_pa` with the trim's `alpha0_rad` and `cd0`.
    pub fn throttle(&self, q_pa: f64, alpha0_rad: f64, cd0: f64) -> f64 {
        self.thrust.throttle_at(q_pa, alpha0_rad, self.gamma0_rad, self.g_m_s2, self.s_ref_m2, cd0, self.mass_kg)
    }
}

/// The trim at one condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trim {
    pub alpha0_rad: f64,
    pub theta0_rad: f64,
    pub cl0: Option<f64>,
    pub cd0: f64,
    /// Trim deflections relative to the case's trim (the plant's δ = 0), rad, per surface; then
    /// the throttle's change from the case's trim throttle when the case has an engine.
    pub delta_rad: Vec<f64>,
}

impl Trim {
    /// The case's derivatives at this trim: CL0 and CD0 of the trim, the others the case's.
    pub fn derivatives(&self, case: Option<&Derivatives>) -> Option<Derivatives> {
        case.cloned().map(|mut d| {
            if let Some(cl) = self.cl0 {
                d.cl0 = cl;
            }
            d.cd0 = self.cd0;
            d
        })
    }
}

/// Orthonormal basis of the null space of `l` (rows × n), by the eigenvectors of lᵀl whose
/// eigenvalue is below 1e-12 of the largest (or all of them when l is zero).
fn null_space(l: &DMatrix<f64>) -> DMatrix<f64> {
    let n = l.ncols();
    if n == 0 {
        return DMatrix::zeros(0, 0);
    }
    let ltl = l.transpose() * l;
    let eig = ltl.symmetric_eigen();
    let max = eig.eigenvalues.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let keep: Vec<usize> = (0..n).filter(|&i| max == 0.0 || eig.eigenvalues[i].abs() <= 1e-12 * max).collect();
    DMatrix::from_fn(n, keep.len(), |i, c| eig.eigenvectors[(i, keep[c])])
}

impl TrimLaw {
    /// The law of `case` (see the module doc).
    pub fn new(case: &Case) -> Self {
        let fc = &case.flight;
        let nc = case.surfaces.len();
        let throttle = match (&case.thrust, &case.derivatives, &case.mass, case.reference.s) {
            (Some(t), Some(d), Some(m), Some(s_ref)) => Some(ThrottleLaw {
                thrust: t.clone(),
                s_ref_m2: s_ref,
                mass_kg: m.m,
                g_m_s2: fc.g,
                gamma0_rad: fc.gamma0_rad(),
                throttle_case: t.trim_throttle(fc, s_ref, d.cd0, m.m),
            }),
            _ => None,
        };
        let base = TrimLaw {
            q_case_pa: fc.q(),
            alpha0_case_rad: fc.alpha0_rad,
            theta0_case_rad: fc.theta0_rad,
            cl0_case: None,
            cd0_case: 0.0,
            alpha_per_cl: 0.0,
            cd_per_cl: 0.0,
            delta_per_cl: vec![0.0; nc],
            pitch_surfaces: Vec::new(),
            method: "no derivatives: the case's trim attitude at every condition".into(),
            throttle,
        };
        let Some(d) = &case.derivatives else { return base };
        Self::from_derivatives(base, d, &case.surfaces)
    }

    fn from_derivatives(mut law: TrimLaw, d: &Derivatives, surfaces: &[String]) -> Self {
        law.cl0_case = Some(d.cl0);
        law.cd0_case = d.cd0;
        let cm_max = d.controls.iter().fold(0.0f64, |m, c| m.max(c.cm.abs()));
        let pitch: Vec<usize> = (0..d.controls.len())
            .filter(|&j| cm_max > 0.0 && d.controls[j].cm.abs() >= PITCH_TRIM_FRACTION * cm_max)
            .collect();
        let lateral = DMatrix::from_fn(3, pitch.len(), |i, c| {
            let cd = &d.controls[pitch[c]];
            [cd.cy, cd.cl_roll, cd.cn][i]
        });
        let n = null_space(&lateral);
        let r = n.ncols();
        let ratio = d.cm_alpha / d.cl_alpha;
        let g: Vec<f64> = (0..r).map(|c| (0..pitch.len()).map(|s| d.controls[pitch[s]].cl * n[(s, c)]).sum()).collect();
        let h: Vec<f64> = (0..r).map(|c| (0..pitch.len()).map(|s| d.controls[pitch[s]].cm * n[(s, c)]).sum()).collect();
        let w: Vec<f64> = h.iter().zip(&g).map(|(h, g)| h - ratio * g).collect();
        let w2: f64 = w.iter().map(|x| x * x).sum();
        let scale: f64 = h.iter().chain(&g).map(|x| x * x).sum::<f64>();
        if r == 0 || w2 <= 1e-18 * scale.max(f64::MIN_POSITIVE) {
            law.alpha_per_cl = 1.0 / d.cl_alpha;
            law.cd_per_cl = d.cd_alpha / d.cl_alpha;
            law.method = "lift by angle of attack only (no surface trims pitch without a lateral moment); \
                          the pitching moment is not balanced"
                .into();
            return law;
        }
        let t: Vec<f64> = w.iter().map(|wi| -ratio * wi / w2).collect();
        let gt: f64 = g.iter().zip(&t).map(|(a, b)| a * b).sum();
        law.alpha_per_cl = (1.0 - gt) / d.cl_alpha;
        for (s, &j) in pitch.iter().enumerate() {
            law.delta_per_cl[j] = (0..r).map(|c| n[(s, c)] * t[c]).sum();
        }
        law.cd_per_cl = d.cd_alpha * law.alpha_per_cl
            + d.controls.iter().zip(&law.delta_per_cl).map(|(c, dd)| c.cd * dd).sum::<f64>();
        law.pitch_surfaces = pitch.iter().map(|&j| surfaces[j].clone()).collect();
        law.method = format!(
            "lift balance CL0 q = CL0_case q_case by alpha and {}, Cm held at the case's trim, no lateral force or moment",
            law.pitch_surfaces.join(" + ")
        );
        law
    }

    /// ΔCL at dynamic pressure `q` (0 at the case's own q, exactly).
    pub fn delta_cl(&self, q_pa: f64) -> f64 {
        match self.cl0_case {
            Some(cl) => cl * (self.q_case_pa / q_pa) - cl,
            None => 0.0,
        }
    }

    /// Trim deflections per trim: one per surface, then the throttle's when the case has an
    /// engine.
    pub fn n_channels(&self) -> usize {
        self.delta_per_cl.len() + usize::from(self.throttle.is_some())
    }

    /// α0 and θ0 at `q`, and the trim deflections into `delta_rad` (one per surface, then the
    /// throttle's: [`Self::n_channels`]); allocation-free.
    pub fn attitude_into(&self, q_pa: f64, delta_rad: &mut [f64]) -> (f64, f64) {
        let dcl = self.delta_cl(q_pa);
        for (o, k) in delta_rad.iter_mut().zip(&self.delta_per_cl) {
            *o = k * dcl + 0.0;
        }
        let da = self.alpha_per_cl * dcl;
        let alpha0 = self.alpha0_case_rad + da;
        if let (Some(t), Some(o)) = (&self.throttle, delta_rad.get_mut(self.delta_per_cl.len())) {
            *o = t.throttle(q_pa, alpha0, self.cd0_case + self.cd_per_cl * dcl) - t.throttle_case;
        }
        (alpha0, self.theta0_case_rad + da)
    }

    /// The trim at `q`.
    pub fn at(&self, q_pa: f64) -> Trim {
        let mut delta = vec![0.0; self.n_channels()];
        let (alpha0_rad, theta0_rad) = self.attitude_into(q_pa, &mut delta);
        let dcl = self.delta_cl(q_pa);
        Trim {
            alpha0_rad,
            theta0_rad,
            cl0: self.cl0_case.map(|c| c + dcl),
            cd0: self.cd0_case + self.cd_per_cl * dcl,
            delta_rad: delta,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ControlDerivatives;

    fn control(name: &str, cl: f64, cm: f64, cy: f64, croll: f64, cn: f64) -> ControlDerivatives {
        ControlDerivatives {
            surface: name.into(),
            cl,
            cd: 0.01,
            cm,
            cy,
            cl_roll: croll,
            cn,
            cl_dot: 0.0,
            cd_dot: 0.0,
            cm_dot: 0.0,
            cy_dot: 0.0,
            cl_roll_dot: 0.0,
            cn_dot: 0.0,
        }
    }

    fn derivatives(controls: Vec<ControlDerivatives>) -> Derivatives {
        Derivatives {
            cl0: 0.5,
            cd0: 0.03,
            cm0: 0.0,
            cl_alpha: 6.0,
            cd_alpha: 0.15,
            cm_alpha: -1.5,
            cl_q: 0.0,
            cm_q: 0.0,
            cd_q: 0.0,
            cl_alphadot: 0.0,
            cm_alphadot: 0.0,
            cl_u: 0.0,
            cd_u: 0.0,
            cm_u: 0.0,
            cy_beta: 0.0,
            cl_beta: 0.0,
            cn_beta: 0.0,
            cy_p: 0.0,
            cl_p: 0.0,
            cn_p: 0.0,
            cy_r: 0.0,
            cl_r: 0.0,
            cn_r: 0.0,
            cy_betadot: 0.0,
            cl_betadot: 0.0,
            cn_betadot: 0.0,
            controls,
            absent_optional: Vec::new(),
        }
    }

    fn law(d: &Derivatives) -> TrimLaw {
        let base = TrimLaw {
            q_case_pa: 1000.0,
            alpha0_case_rad: 0.04,
            theta0_case_rad: 0.04,
            cl0_case: None,
            cd0_case: 0.0,
            alpha_per_cl: 0.0,
            cd_per_cl: 0.0,
            delta_per_cl: vec![0.0; d.controls.len()],
            pitch_surfaces: Vec::new(),
            method: String::new(),
            throttle: None,
        };
        let names: Vec<String> = d.controls.iter().map(|c| c.surface.clone()).collect();
        TrimLaw::from_derivatives(base, d, &names)
    }

    /// The equations of the module doc hold at another q: lift balance, Cm, and the lateral
    /// coefficients zero; the ailerons (small Cm) do not trim; a V-tail pair deflects alike.
    #[test]
    fn a_v_tail_trims_pitch_symmetrically_and_balances_lift() {
        let d = derivatives(vec![
            control("aileron_L", 0.54, -0.096, 0.02, 0.16, -0.0007),
            control("aileron_R", 0.54, -0.096, -0.02, -0.16, 0.0007),
            control("ruddervator_L", 0.19, -0.95, -0.097, 0.008, 0.031),
            control("ruddervator_R", 0.19, -0.95, 0.097, -0.008, -0.031),
        ]);
        let l = law(&d);
        assert_eq!(l.pitch_surfaces, vec!["ruddervator_L", "ruddervator_R"]);
        let q = 1500.0;
        let t = l.at(q);
        let da = t.alpha0_rad - 0.04;
        let dd = &t.delta_rad;
        let sum =
            |f: &dyn Fn(&ControlDerivatives) -> f64| -> f64 { d.controls.iter().zip(dd).map(|(c, x)| f(c) * x).sum() };
        let cl = 0.5 + d.cl_alpha * da + sum(&|c| c.cl);
        let eps = 64.0 * f64::EPSILON;
        assert!((cl * q - 0.5 * 1000.0).abs() <= eps * 500.0, "lift {cl}");
        assert!((d.cm_alpha * da + sum(&|c| c.cm)).abs() <= eps);
        let lateral: [fn(&ControlDerivatives) -> f64; 3] = [|c| c.cy, |c| c.cl_roll, |c| c.cn];
        for f in lateral {
            assert!(sum(&f).abs() <= eps, "lateral");
        }
        assert_eq!((dd[0], dd[1]), (0.0, 0.0));
        assert!((dd[2] - dd[3]).abs() <= eps && dd[2] != 0.0);
        assert_eq!(t.theta0_rad - t.alpha0_rad, 0.0);
        assert_eq!(t.cl0, Some(0.5 * 1000.0 / 1500.0));
    }

    #[test]
    fn the_case_q_gives_the_case_trim_exactly() {
        let d = derivatives(vec![control("elevator", 0.4, -1.2, 0.0, 0.0, 0.0)]);
        let t = law(&d).at(1000.0);
        assert_eq!((t.alpha0_rad, t.theta0_rad, t.cl0, t.cd0), (0.04, 0.04, Some(0.5), 0.03));
        assert_eq!(t.delta_rad, vec![0.0]);
    }

    /// One elevator: the 2×2 system solved by hand.
    #[test]
    fn one_elevator_matches_the_two_by_two_solution() {
        let d = derivatives(vec![control("elevator", 0.4, -1.2, 0.0, 0.0, 0.0)]);
        let t = law(&d).at(2000.0);
        let dcl = 0.5 * 1000.0 / 2000.0 - 0.5;
        let det = 6.0 * -1.2 - 0.4 * -1.5;
        let da = (dcl * -1.2) / det;
        let de = (6.0 * 0.0 - (-1.5) * dcl) / det;
        assert!((t.alpha0_rad - 0.04 - da).abs() < 1e-15);
        assert!((t.delta_rad[0] - de).abs() < 1e-15);
    }

    #[test]
    fn without_a_pitch_surface_the_angle_of_attack_takes_the_lift() {
        let d = derivatives(vec![]);
        let l = law(&d);
        assert!(l.method.contains("not balanced"));
        let t = l.at(2000.0);
        assert!((t.alpha0_rad - 0.04 - (-0.25 / 6.0)).abs() < 1e-15);
    }
}
