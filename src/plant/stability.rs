//! Open-loop stability of a plant model: which roots are unstable, what they are called, and
//! whether running the model would be running something broken.
//!
//! Many aircraft are open-loop unstable in a slow mode (a spiral mode doubling in 20 s, a
//! divergent phugoid) and a controller test must run them. The policy, the same for
//! `aeroplant simulate`, `aeroplant run` and every other user of [`crate::plant::DiscretePlant`]:
//!
//! * every root with Re λ above a small threshold ([`UNSTABLE_RE_TOL`], [`UNSTABLE_RE_REL`]) is reported by name with its time to double
//!   ln 2 / Re λ (the plant runs, and says so: stderr, Info, Status);
//! * refused unless `allow_unstable` is set: an unstable root dominated by an elastic mode
//!   (flutter, or structural divergence, at the model's flight condition), or any root that
//!   doubles faster than [`MIN_TIME_TO_DOUBLE_S`] (a rigid-body divergence no pilot or
//!   controller test would call flight physics of the airframe as modelled).
//!
//! Names are the ones `aeroplant analyze` gives ([`crate::analysis::name_roots`], one vocabulary
//! and one set of thresholds): every root of the plant's A is named from the eigenvector's
//! energies over the state names ([`crate::analysis::name_roots_of_states`]), the modal
//! coordinates of the assembled models (`xi:<mode>`, `xidot:<mode>`, `lag:<l>`; the six unit
//! rigid modes Tx, Ty, Tz, Rx, Ry, Rz read in stability axes at the model's trim) or
//! stability-axis states (`u`, `w`, `q`, `theta`, `beta`, `p`, `r`, `phi`, …). The plant's model
//! carries no generalized masses, so the energies are unweighted ([`ModeInfo::from_name`]);
//! actuator and gust states are not read. A root "dominated by an elastic mode" is one the namer
//! calls `elastic:<mode>`.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::analysis::{self, ModeInfo};
use crate::statespace::Trim;

/// Roots with Re λ above max(this, [`UNSTABLE_RE_REL`] · max|A_ij|) (1/s) count as unstable:
/// the rigid-body zero roots (position, heading) come out of the eigensolver at rounding level
/// relative to the matrix scale (1e-6 for the bundled model, whose max|A_ij| is 3e3).
pub const UNSTABLE_RE_TOL: f64 = 1e-6;
/// Relative part of the instability threshold: ten times the namer's zero-root tolerance
/// ([`crate::analysis::ZERO_ROOT_REL`]), so an unstable root is never a zero root.
pub const UNSTABLE_RE_REL: f64 = 1e-8;
/// Faster divergence than this (time to double, s) is refused unless allowed.
pub const MIN_TIME_TO_DOUBLE_S: f64 = 0.5;

/// One unstable root.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnstableMode {
    /// The root's name in the analysis vocabulary ([`crate::analysis::name_roots`]): `spiral`,
    /// `dutch-roll`, `phugoid`, `short-period` (`-1`, `-2` among several real ones), `roll`,
    /// `lateral-real-<i>`, `elastic:<mode>`, `rigid:<mode>`, `lag` or `unnamed`.
    pub name: String,
    pub re_per_s: f64,
    pub im_rad_s: f64,
    pub time_to_double_s: f64,
    /// Dominated by an elastic mode.
    pub elastic: bool,
}

impl UnstableMode {
    /// Refused unless allowed (module doc).
    pub fn is_broken(&self) -> bool {
        self.elastic || self.time_to_double_s < MIN_TIME_TO_DOUBLE_S
    }

    /// `spiral (+0.0310 1/s, doubles in 22.4 s)`.
    pub fn describe(&self) -> String {
        let osc = if self.im_rad_s.abs() > 0.0 { format!(" ± {:.4}i", self.im_rad_s.abs()) } else { String::new() };
        format!("{} ({:+.4}{osc} 1/s, doubles in {:.3} s)", self.name, self.re_per_s, self.time_to_double_s)
    }
}

/// The one stderr line of a plant that runs with unstable roots (None when there are none).
pub fn warning_line(modes: &[UnstableMode]) -> Option<String> {
    if modes.is_empty() {
        return None;
    }
    let list: Vec<String> = modes.iter().map(|m| m.describe()).collect();
    Some(format!("aeroplant: warning: the model is open-loop unstable: {}; it runs", list.join(", ")))
}

/// The unstable roots of `a` (states named `state_names`, stability axes at `trim`), each named
/// (module doc), fastest first.
pub fn unstable_modes(a: &DMatrix<f64>, state_names: &[String], trim: &Trim) -> Vec<UnstableMode> {
    let Ok(pairs) = analysis::eig(a, "plant A") else { return Vec::new() };
    let tol = UNSTABLE_RE_TOL.max(UNSTABLE_RE_REL * analysis::max_abs(a));
    let names = analysis::name_roots_of_states(a, &pairs, state_names, trim, ModeInfo::from_name);
    let mut out: Vec<UnstableMode> = pairs
        .iter()
        .zip(names)
        .filter(|(p, _)| p.value.re > tol && p.value.im >= 0.0)
        .map(|(p, name)| UnstableMode {
            elastic: analysis::is_elastic_mode(&name),
            name,
            re_per_s: p.value.re,
            im_rad_s: p.value.im,
            time_to_double_s: std::f64::consts::LN_2 / p.value.re,
        })
        .collect();
    out.sort_by(|a, b| a.time_to_double_s.total_cmp(&b.time_to_double_s));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn trim() -> Trim {
        Trim { v_m_s: 50.0, rho_kg_m3: 1.2, q_pa: 1500.0, mach: 0.15, alpha0_rad: 0.0, theta0_rad: 0.0, g_m_s2: 9.81 }
    }

    /// A = P J P⁻¹ over the states (β, p, r, φ): a Dutch roll −0.5 ± 2i (sideslip and yaw), a
    /// roll subsidence −15 (roll rate) and an unstable spiral +0.03 (p = λφ small beside
    /// r ≈ gφ/V).
    fn lateral() -> DMatrix<f64> {
        let p = DMatrix::from_column_slice(
            4,
            4,
            &[1.0, 0.2, 1.5, 0.1, 0.3, 0.1, -0.5, 0.2, 0.01, -15.0, 0.5, 1.0, 0.01, 0.03, 0.196, 1.0],
        );
        let mut j = DMatrix::zeros(4, 4);
        (j[(0, 0)], j[(0, 1)], j[(1, 0)], j[(1, 1)]) = (-0.5, 2.0, -2.0, -0.5);
        (j[(2, 2)], j[(3, 3)]) = (-15.0, 0.03);
        &p * j * p.clone().try_inverse().unwrap()
    }

    #[test]
    fn names_are_the_analysis_names_and_the_policy_holds() {
        // The analysis namer's lateral modes; only the spiral is unstable: runs, named.
        let m = unstable_modes(&lateral(), &names(&["beta", "p", "r", "phi"]), &trim());
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!(m[0].name, "spiral");
        assert!((m[0].time_to_double_s - std::f64::consts::LN_2 / 0.03).abs() < 1e-6);
        assert!(!m[0].is_broken());
        // An unstable elastic oscillation (flutter): refused.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -100.0, 0.2]);
        let m = unstable_modes(&a, &names(&["xi:E01", "xidot:E01"]), &trim());
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].name, "elastic:E01");
        assert!(m[0].elastic && m[0].is_broken());
        // A fast pitch divergence (q̇ = q + 9θ): a real longitudinal root, refused; the zero
        // root of the heading is not unstable.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 9.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let m = unstable_modes(&a, &names(&["q", "theta", "psi"]), &trim());
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!(m[0].name, "short-period-1");
        assert!(!m[0].elastic && m[0].time_to_double_s < MIN_TIME_TO_DOUBLE_S && m[0].is_broken());
        // States the namer does not read (actuators): unnamed, refused only when fast.
        let a = DMatrix::from_row_slice(1, 1, &[0.1]);
        let m = unstable_modes(&a, &names(&["act:elevator:delta"]), &trim());
        assert_eq!(m[0].name, crate::analysis::UNNAMED);
        assert!(!m[0].is_broken());
    }

    #[test]
    fn an_unstable_root_is_never_a_zero_root_of_the_namer() {
        for scale in [1e-3, 1.0, 3e3, 1e6] {
            let unstable = UNSTABLE_RE_TOL.max(UNSTABLE_RE_REL * scale);
            assert!(unstable > crate::analysis::ZERO_ROOT_REL * f64::max(scale, 1.0));
        }
    }
}
