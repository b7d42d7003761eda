//! The steady part of the AIC: the vortex-lattice method (VLM).
//!
//! Each panel carries a horseshoe vortex: the bound vortex on its 1/4-chord (doublet) line and
//! two trailing legs from the line's ends to x = +∞, parallel to the onflow. Compressibility
//! enters by the Prandtl–Glauert (Göthert) transformation: the geometry is stretched
//! `x' = x/β`, `β = √(1 − M²)`, and the incompressible Biot–Savart velocities of the stretched
//! lattice are the compressible normalwash (the potential jump, hence the circulation, is the
//! same in both problems; the `u` component scales by `1/β`).
//!
//! Normalisation: a lifting pressure `Δc_p` on a panel of streamwise chord `Δx` is a bound
//! circulation `Γ = Δc_p V Δx / 2`, so the steady influence matrix is
//!
//! `A0[r, s] = (Δx_s / 2) · n_r · v_s(x_r)`, v_s the velocity of a unit horseshoe s,
//!
//! the normalwash `w/V` at normalwash point r per unit `Δc_p` on panel s. `A0` has the same
//! normalisation as the doublet-lattice increment ([`crate::dlm`]), and `A0 + ΔA(k)` is the
//! full AIC (Rodden's "VLM + incremental DLM").
//!
//! Singular cases (a receiving point on the line of a vortex segment) contribute zero.

use nalgebra::DMatrix;

use crate::geometry::{PanelSet, Vec3};
use crate::parallel;

/// Velocity at `p` of a straight vortex segment `a → b` of unit circulation (Biot–Savart).
#[inline]
fn segment(p: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let r1 = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let r2 = [p[0] - b[0], p[1] - b[1], p[2] - b[2]];
    let r0 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let c = [r1[1] * r2[2] - r1[2] * r2[1], r1[2] * r2[0] - r1[0] * r2[2], r1[0] * r2[1] - r1[1] * r2[0]];
    let c2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    let n1 = (r1[0] * r1[0] + r1[1] * r1[1] + r1[2] * r1[2]).sqrt();
    let n2 = (r2[0] * r2[0] + r2[1] * r2[1] + r2[2] * r2[2]).sqrt();
    let l2 = r0[0] * r0[0] + r0[1] * r0[1] + r0[2] * r0[2];
    if n1 == 0.0 || n2 == 0.0 || c2 <= 1e-24 * l2 * l2 {
        return [0.0; 3];
    }
    let f = (r0[0] * (r1[0] / n1 - r2[0] / n2) + r0[1] * (r1[1] / n1 - r2[1] / n2) + r0[2] * (r1[2] / n1 - r2[2] / n2))
        / (4.0 * std::f64::consts::PI * c2);
    [c[0] * f, c[1] * f, c[2] * f]
}

/// Velocity at `p` of a semi-infinite vortex from `a` to x = +∞ (unit circulation):
/// `(d × r)/|d × r|² (1 + d·r/|r|)/(4π)`, `d = e_x`, `r = p − a`.
#[inline]
fn trailing(p: Vec3, a: Vec3, scale_len: f64) -> Vec3 {
    let r = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    // d × r with d = (1, 0, 0)
    let c = [0.0, -r[2], r[1]];
    let c2 = r[1] * r[1] + r[2] * r[2];
    let nr = (r[0] * r[0] + c2).sqrt();
    if nr == 0.0 || c2 <= 1e-24 * scale_len * scale_len {
        return [0.0; 3];
    }
    let f = (1.0 + r[0] / nr) / (4.0 * std::f64::consts::PI * c2);
    [0.0, c[1] * f, c[2] * f]
}

/// Normalwash `n · v` at `p` of the unit horseshoe on the line `a → b`, all points already
/// stretched in x; `inv_beta` scales the x-velocity back.
#[inline]
pub(crate) fn horseshoe_normalwash(p: Vec3, n: Vec3, a: Vec3, b: Vec3, inv_beta: f64) -> f64 {
    let span = ((b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
    let vb = segment(p, a, b);
    let vl = trailing(p, a, span);
    let vr = trailing(p, b, span);
    // horseshoe: +inf -> a (minus the a -> +inf leg), a -> b, b -> +inf
    let v = [vb[0] - vl[0] + vr[0], vb[1] - vl[1] + vr[1], vb[2] - vl[2] + vr[2]];
    n[0] * v[0] * inv_beta + n[1] * v[1] + n[2] * v[2]
}

/// The steady influence matrix `A0` (rows: normalwash points, columns: panels) at Mach `mach`,
/// evaluated on `threads` threads.
pub fn steady_aic(set: &PanelSet, mach: f64, threads: usize) -> DMatrix<f64> {
    let n = set.len();
    let beta = (1.0 - mach * mach).sqrt();
    let inv_beta = 1.0 / beta;
    let st = |p: Vec3| [p[0] * inv_beta, p[1], p[2]];
    let recv: Vec<(Vec3, Vec3)> = set.geom.iter().map(|g| (st(g.control), g.normal)).collect();
    let mut a = DMatrix::<f64>::zeros(n, n);
    parallel::fill_columns(a.as_mut_slice(), n, threads, |s, col| {
        let g = &set.geom[s];
        let (la, lb) = (st(g.line[0]), st(g.line[1]));
        let half_chord = 0.5 * g.chord;
        for (r, out) in col.iter_mut().enumerate() {
            let (p, nr) = recv[r];
            *out = half_chord * horseshoe_normalwash(p, nr, la, lb, inv_beta);
        }
    });
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn infinite_line_limit() {
        // A long bound segment along +y: v = Γ/(2π d) at distance d, along e_y × e_z = +x above it.
        let v = segment([0.0, 0.0, 1.0], [0.0, -1e6, 0.0], [0.0, 1e6, 0.0]);
        let want = 1.0 / (2.0 * std::f64::consts::PI);
        assert!((v[0] - want).abs() < 1e-9, "{v:?}");
        assert!(v[1].abs() < 1e-15 && v[2].abs() < 1e-15);
    }

    #[test]
    fn trailing_leg_is_half_of_infinite_line_at_its_start() {
        let v = trailing([0.0, 1.0, 0.0], [0.0, 0.0, 0.0], 1.0);
        let want = 1.0 / (4.0 * std::f64::consts::PI);
        assert!((v[2] - want).abs() < 1e-15, "{v:?}");
        // and agrees with a very long finite segment
        let s = segment([0.3, 1.0, 0.2], [0.0, 0.0, 0.0], [1e7, 0.0, 0.0]);
        let t = trailing([0.3, 1.0, 0.2], [0.0, 0.0, 0.0], 1.0);
        for i in 0..3 {
            assert!((s[i] - t[i]).abs() < 1e-8, "{s:?} {t:?}");
        }
    }

    #[test]
    fn own_horseshoe_is_downwash() {
        // Unit-span panel, chord 1: control point 0.5 aft of the bound vortex.
        let w = horseshoe_normalwash([0.5, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -0.5, 0.0], [0.0, 0.5, 0.0], 1.0);
        // bound: -(1/4π)(1/0.5)·2·0.5/√0.5 ... compare with the closed form
        let pi = std::f64::consts::PI;
        let (x, e) = (0.5f64, 0.5f64);
        let bound = -(1.0 / (4.0 * pi * x)) * (2.0 * e / (x * x + e * e).sqrt());
        let legs = -2.0 * (1.0 / (4.0 * pi * e)) * (1.0 + x / (x * x + e * e).sqrt());
        assert!((w - (bound + legs)).abs() < 1e-14, "{w} vs {}", bound + legs);
    }
}
