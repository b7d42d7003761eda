//! The rigid-body zero-root check of an assembled model: as many zero roots as the structure's
//! rigid null space (or the stability-axis model's kinematic states) predicts, and no spurious
//! unstable rigid-body root. Run after every assembly (`aeroplant analyze` reports it).

use crate::model::ModeKind;
use crate::unified::Assembled;

use super::{is_zero_mode, Root};

/// Outcome of the rigid-body zero-root check.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ZeroRootCheck {
    pub expected_zero_roots: usize,
    pub found_zero_roots: usize,
    /// Unstable roots dominated by rigid-body motion (re, im).
    pub spurious_unstable: Vec<(f64, f64)>,
    pub ok: bool,
}

/// Zero-root / spurious-root check of an assembled model: the rigid-body modes that carry no
/// aerodynamic or elastic stiffness (position, heading; or the four kinematic states of the
/// stability-axis model) must come out as zero roots, and no root dominated by rigid-body motion
/// may be unstable.
pub fn check_rigid_roots(asm: &Assembled, roots: &[Root]) -> ZeroRootCheck {
    let n = asm.mode_names.len();
    let n_rigid = asm.mode_kinds.iter().filter(|k| **k == ModeKind::Rigid).count();
    let expected = if asm.modal_from_stability.is_some() {
        4
    } else if n_rigid == 0 {
        0 // a purely elastic model (the SVD of an n×0 block is not defined)
    } else {
        // The rigid columns of the stiffness block −M̄⁻¹K̄ that are dependent (null space)
        // give zero roots: rigid count minus their numerical rank (SVD, relative tol 1e-6).
        let a = &asm.model.a;
        let blk = a.view((n, 0), (n, n_rigid)).into_owned();
        let scale = (n..2 * n).flat_map(|i| (0..n).map(move |j| (i, j))).fold(0.0f64, |m, ij| m.max(a[ij].abs()));
        let sv = blk.singular_values();
        let rank = sv.iter().filter(|&&x| x > 1e-6 * scale.max(f64::MIN_POSITIVE)).count();
        n_rigid - rank
    };
    let found = roots.iter().filter(|r| is_zero_mode(&r.mode)).count();
    let scale = asm.model.a.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
    let spurious: Vec<(f64, f64)> =
        roots.iter().filter(|r| r.re > 1e-9 * scale && r.mode == "rigid-zero").map(|r| (r.re, r.im)).collect();
    ZeroRootCheck {
        expected_zero_roots: expected,
        found_zero_roots: found,
        ok: expected == found && spurious.is_empty(),
        spurious_unstable: spurious,
    }
}
