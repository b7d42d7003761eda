//! The doublet-lattice method (DLM): from a lattice of flat trapezoidal panels to the panel
//! aerodynamic influence matrix `Q_jj(ik)` and to the generalized aerodynamic forces
//! `Q_hh(ik)`, `Q_hc(ik)`, `Q_hG(ik)` of a case.
//!
//! # What this crate owns
//!
//! | module | owns | equations |
//! |---|---|---|
//! | [`geometry`] | panels (read from `panels.json` or laid out by [`geometry::WingSpec`]), their derived quantities (normal, area, chord, normalwash point, doublet line) and every geometric check | corner conventions of the panel file |
//! | [`vlm`] | the steady part: horseshoe vortices on the 1/4-chord lines, Prandtl–Glauert compressibility | Biot–Savart, Göthert/Prandtl–Glauert stretching |
//! | [`kernel`] | Landahl's nonplanar kernel and its steady part, the incremental kernel `K − K0`, the approximation of the kernel integrals I1, I2 | Landahl 1967; Rodden, Giesing & Kálmán 1971; Desmarais 1982 (Laschka 1963 as an alternative) |
//! | [`dlm`] | the oscillatory increment (quartic approximation over each doublet line, closed-form spanwise integrals), the AIC and `Q_jj = −(A_VLM + ΔA_DLM(k))⁻¹`, the parallel evaluation | Albano & Rodden 1969; Rodden, Taylor & McIntosh 1998 |
//! | [`parallel`] | the column-parallel fill over the cores (`std::thread::scope`) | |
//! | [`generalize`] | `Q = GLᵀ Q_jj W` with `W = −(D1 + i (k/b) D2)`, and the gust columns with the penetration phase | |
//!
//! # Conventions
//!
//! Aero frame: x downstream (along the onflow), y to the right, z up. `Q_jj` maps the normalwash
//! at the normalwash points, as an angle `w/V` (positive: the air comes at the panel from the side
//! its normal points away from, i.e. an angle of attack), to the lifting-pressure coefficient
//! `Δc_p = (p_lower − p_upper)/q` at the panels (positive along the normal): the sign convention
//! of panelaero and of NASTRAN's `QKJ`, so that `Q = GLᵀ Q_jj W` reproduces NASTRAN-signed
//! `QHH`. The reduced frequency given to every public function is ours, `k = ω b / V`, with `b`
//! the reference semichord of the case; the kernel works with `k_p = ω/V = k/b` (1/m) internally.
//!
//! Every error is one line that names the panel, the value or the matrix ([`DlmError`]).

pub mod dlm;
pub mod generalize;
pub mod geometry;
pub mod kernel;
pub mod parallel;
pub mod vlm;

pub use dlm::{Aic, AicOptions, SpanwiseFit};
pub use generalize::{GeneralizedForces, Generalizer};
pub use geometry::{Panel, PanelFile, PanelGeom, PanelSet, Spacing, WingSpec};
pub use kernel::IntegralApprox;

pub use nalgebra::Complex;

/// One complex number of the AIC.
pub type C64 = Complex<f64>;

/// A DLM error; `Display` is one line naming the panel, the value or the matrix at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DlmError {
    /// A defective panel (0-based index, as in the `panels` array of `panels.json`).
    #[error("panel {index}: {message}")]
    Panel { index: usize, message: String },
    /// The Mach number is outside the subsonic range of the method.
    #[error("Mach {mach}: {message}")]
    Mach { mach: f64, message: String },
    /// A reduced frequency is negative or not a number.
    #[error("k[{index}] = {k}: reduced frequencies must be finite and >= 0")]
    ReducedFrequency { index: usize, k: f64 },
    /// A matrix or vector of the wrong size or with bad entries.
    #[error("{what}: {message}")]
    Input { what: String, message: String },
    /// The panel file could not be read or parsed.
    #[error("{file}: {message}")]
    File { file: String, message: String },
    /// The AIC could not be factorised (singular at this k).
    #[error("AIC at k = {k}: singular matrix (LU found a zero pivot)")]
    Singular { k: f64 },
}

/// Check a Mach number: the DLM here is the subsonic method, `0 <= M < 1`.
pub fn check_mach(mach: f64) -> Result<(), DlmError> {
    if mach.is_nan() {
        return Err(DlmError::Mach { mach, message: "not a number".into() });
    }
    if mach < 0.0 {
        return Err(DlmError::Mach { mach, message: "must be >= 0".into() });
    }
    if mach >= 1.0 {
        return Err(DlmError::Mach {
            mach,
            message: "must be < 1: the doublet-lattice method is subsonic (no supersonic kernel here)".into(),
        });
    }
    Ok(())
}

/// Check a list of reduced frequencies (ours, `k = ω b / V`): finite and `>= 0`.
pub fn check_k(k: &[f64]) -> Result<(), DlmError> {
    for (index, &kk) in k.iter().enumerate() {
        if !kk.is_finite() || kk < 0.0 {
            return Err(DlmError::ReducedFrequency { index, k: kk });
        }
    }
    Ok(())
}
