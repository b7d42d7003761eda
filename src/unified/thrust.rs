//! The engine's input channel (`[thrust]` of a case): a thrust T = throttle · T_max along the
//! body-fixed unit vector d through the point p of the thrust line, after the control surfaces
//! among the model's input channels.
//!
//! In the equation of motion of [`crate::unified`] the thrust is a generalized force,
//!
//! ```text
//! M ξ̈ + … = q [ … ] + f_T · throttle,     f_T = T_max Φ_t(p)ᵀ d,
//! ```
//!
//! with Φ_t(p) the 3 × n translation of the point per modal coordinate: for the unit rigid
//! modes the exact rigid motion (Tx, Ty, Tz move it by e_x, e_y, e_z; Rx, Ry, Rz by e_i × p, so
//! f_T carries the force T d and its moment p × T d about the c.g.), for the elastic modes the
//! mode shapes of the `[[sensors]]` point named by `shape` (the engine mount), or zero without
//! one. The channel has no aerodynamic and no inertial terms: its columns of A1c, A2c, E_c and
//! M_c are zero, and its A0c column is f_T / q, so that B's δ column is q M̄⁻¹ (f_T / q) =
//! M̄⁻¹ f_T. [`with_engine`] places the channel in copies of the structure and aerodynamics
//! at one condition (q), before [`crate::unified::build_at`]; everything downstream (the state
//! space, the sensor outputs through ξ̈, the frequency-domain transfer of the same matrices)
//! then sees the thrust as it sees a surface.
//!
//! Not modelled: the change of thrust with speed, altitude or angle of attack (no propulsive
//! derivatives), the rotation of the thrust line by the elastic deformation (no follower
//! force), the propeller's gyroscopic and slipstream effects. The trim thrust itself is part of
//! the trim force balance of [`crate::unified::derivatives`]; the channel carries the throttle
//! perturbation about the trim throttle of [`crate::model::Thrust::trim_throttle`].

use nalgebra::{DMatrix, DVector};

use crate::model::{Case, ModeKind, Thrust, RIGID_MODE_NAMES};
use crate::unified::{AeroMatrices, Structure};

/// f_T (one entry per selected mode, N per unit throttle, in the modal coordinates' force
/// units): see the module doc. `mode_names`/`mode_kinds` are the selected modes', `unit_rigid`
/// whether the first six are the unit rigid modes.
pub fn generalized_force(
    thrust: &Thrust,
    s: &Structure,
    mode_names: &[String],
    mode_kinds: &[ModeKind],
    unit_rigid: bool,
) -> DVector<f64> {
    let n = mode_names.len();
    let force = thrust.direction_body.map(|d| d * thrust.max_n);
    let shape = thrust.shape.as_ref().and_then(|name| s.sensors.iter().find(|sh| &sh.name == name));
    let mut f = DVector::zeros(n);
    for j in 0..n {
        let t: [f64; 3] = match shape {
            Some(sh) => [sh.phs[(0, j)], sh.phs[(1, j)], sh.phs[(2, j)]],
            None if unit_rigid && j < 6 => rigid_translation(j, &thrust.point_body_m),
            None => {
                debug_assert!(mode_kinds[j] == ModeKind::Elastic || !unit_rigid);
                [0.0; 3]
            }
        };
        f[j] = t[0] * force[0] + t[1] * force[1] + t[2] * force[2];
    }
    f
}

/// Translation of the point `p` per unit rigid mode `j` (Tx, Ty, Tz, Rx, Ry, Rz).
fn rigid_translation(j: usize, p: &[f64; 3]) -> [f64; 3] {
    debug_assert!(j < RIGID_MODE_NAMES.len());
    match j {
        0..=2 => {
            let mut e = [0.0; 3];
            e[j] = 1.0;
            e
        }
        // e_i × p
        3 => [0.0, -p[2], p[1]],
        4 => [p[2], 0.0, -p[0]],
        _ => [-p[1], p[0], 0.0],
    }
}

/// Copies of `s` and `aero` with the engine's channel inserted at column `nc` (after the
/// surfaces, before the gust axes): zero inertial and aerodynamic columns, and `f / q` in A0c so
/// that B's δ column is M̄⁻¹ f.
pub fn with_channel(
    s: &Structure,
    aero: &AeroMatrices,
    nc: usize,
    f: &DVector<f64>,
    q: f64,
) -> (Structure, AeroMatrices) {
    let insert = |m: &DMatrix<f64>| m.clone().insert_column(nc, 0.0);
    let mut s2 = s.clone();
    s2.m_c = insert(&s.m_c);
    let mut a2 = aero.clone();
    a2.a0c = insert(&aero.a0c);
    for i in 0..f.len() {
        a2.a0c[(i, nc)] = f[i] / q;
    }
    a2.a1c = insert(&aero.a1c);
    a2.a2c = insert(&aero.a2c);
    a2.e_c = insert(&aero.e_c);
    (s2, a2)
}

/// The structure and aerodynamics of `case`'s selected modes `mode_idx` with the engine's
/// channel at dynamic pressure `q` (see the module doc); `None` for a case without an engine.
pub fn with_engine(
    case: &Case,
    q: f64,
    mode_idx: &[usize],
    s: &Structure,
    aero: &AeroMatrices,
) -> Option<(Structure, AeroMatrices)> {
    let t = case.thrust.as_ref()?;
    let names: Vec<String> = mode_idx.iter().map(|&i| case.modes[i].name.clone()).collect();
    let kinds: Vec<ModeKind> = mode_idx.iter().map(|&i| case.modes[i].kind).collect();
    let unit_rigid = case.selects_unit_rigid(mode_idx);
    let f = generalized_force(t, s, &names, &kinds, unit_rigid);
    Some(with_channel(s, aero, case.surfaces.len(), &f, q))
}
