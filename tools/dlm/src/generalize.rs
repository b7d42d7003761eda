//! Generalisation: from the panel AIC `Q_jj(k)` to the generalized aerodynamic forces of a
//! case, `Q_hh(ik)`, `Q_hc(ik)` and the gust columns `Q_hG(ik)`.
//!
//! # Equations
//!
//! With the case's normalwash matrices `D1`, `D2` (n_panels × (n_modes + n_controls)) and force
//! transfer `GL` (n_panels × n_modes):
//!
//! - `W(k) = −(D1 + i (k/b) D2)`: the normalwash `w/V` of each mode/control column at the
//!   normalwash points (`D1` the slope part, `D2` the normal displacement; `k/b = ω/V`);
//! - `Q(k) = GLᵀ · Q_jj(k) · W(k)`; `Q_hh = Q[:, :n_modes]`, `Q_hc = Q[:, n_modes:]` (NASTRAN
//!   sign: the force along the modal coordinate is `+q∞ Q ξ`).
//!
//! Gust columns, per unit gust angle: `W_G(k)[j, c] = (n_j · d_c) · exp(−i (k/b)(x_j − x_ref))`
//! with `d_w = (0, 0, 1)` (`w_gust`: the air moves up) and `d_v = (0, 1, 0)` (`v_gust`: the
//! air moves to +y), `x_j` the x of panel j's normalwash point and `x_ref` where the gust front
//! is at t = 0 (the c.g.); a panel `x_j − x_ref` aft of it meets the gust that much later, which
//! is the phase lag. `Q_hG(k) = GLᵀ · Q_jj(k) · W_G(k)`; at k = 0 the `w_gust` column equals the
//! pitch (α) column and `v_gust` the yaw column of `Q_hh`, as an upward gust is an angle of attack
//! and a gust toward +y a sideslip of the opposite sign.

use nalgebra::{Complex, DMatrix};

use crate::geometry::PanelSet;
use crate::{DlmError, C64};

/// The gust axes, in column order of `Q_hG`.
pub const GUST_AXES: [&str; 2] = ["w_gust", "v_gust"];

/// Generalized forces at one k.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneralizedForces {
    pub k: f64,
    /// n_modes × n_modes.
    pub qhh: DMatrix<C64>,
    /// n_modes × n_controls.
    pub qhc: DMatrix<C64>,
    /// n_modes × 2 (`w_gust`, `v_gust`).
    pub qhg: DMatrix<C64>,
}

/// The case's normalwash and force matrices with the panel positions.
#[derive(Debug, Clone)]
pub struct Generalizer {
    pub d1: DMatrix<f64>,
    pub d2: DMatrix<f64>,
    pub gl: DMatrix<f64>,
    /// x of each normalwash point (m) and each panel's unit normal.
    pub x: Vec<f64>,
    pub normals: Vec<[f64; 3]>,
    /// Reference semichord b (m) of k = ω b / V.
    pub b_ref: f64,
    /// x of the gust front at t = 0 (the c.g.), m.
    pub x_ref: f64,
}

impl Generalizer {
    /// Check the shapes (`D1`, `D2`: n × (n_modes + n_controls); `GL`: n × n_modes).
    pub fn new(
        set: &PanelSet,
        d1: DMatrix<f64>,
        d2: DMatrix<f64>,
        gl: DMatrix<f64>,
        b_ref: f64,
        x_ref: f64,
    ) -> Result<Generalizer, DlmError> {
        let n = set.len();
        let bad = |what: &str, message: String| DlmError::Input { what: what.into(), message };
        for (name, m) in [("D1", &d1), ("D2", &d2), ("GL", &gl)] {
            if m.nrows() != n {
                return Err(bad(name, format!("{} rows, but the panel model has {n} panels", m.nrows())));
            }
            if let Some(i) = m.iter().position(|v| !v.is_finite()) {
                return Err(bad(name, format!("entry ({}, {}) is not finite", i % n + 1, i / n + 1)));
            }
        }
        if d1.ncols() != d2.ncols() {
            return Err(bad("D2", format!("{} columns, but D1 has {}", d2.ncols(), d1.ncols())));
        }
        if gl.ncols() > d1.ncols() {
            return Err(bad("GL", format!("{} modes, but D1 has only {} columns", gl.ncols(), d1.ncols())));
        }
        if !(b_ref.is_finite() && b_ref > 0.0) {
            return Err(bad("b_ref_semichord", format!("{b_ref}: must be > 0")));
        }
        if !x_ref.is_finite() {
            return Err(bad("x_ref", format!("{x_ref}: must be finite")));
        }
        Ok(Generalizer {
            d1,
            d2,
            gl,
            x: set.geom.iter().map(|g| g.control[0]).collect(),
            normals: set.geom.iter().map(|g| g.normal).collect(),
            b_ref,
            x_ref,
        })
    }

    pub fn n_modes(&self) -> usize {
        self.gl.ncols()
    }

    pub fn n_controls(&self) -> usize {
        self.d1.ncols() - self.gl.ncols()
    }

    /// `W(k) = −(D1 + i (k/b) D2)`.
    pub fn normalwash(&self, k: f64) -> DMatrix<C64> {
        let kp = k / self.b_ref;
        DMatrix::from_fn(self.d1.nrows(), self.d1.ncols(), |i, j| -Complex::new(self.d1[(i, j)], kp * self.d2[(i, j)]))
    }

    /// `W_G(k)`: the gust normalwash (columns `w_gust`, `v_gust`) with the penetration phase.
    pub fn gust_normalwash(&self, k: f64) -> DMatrix<C64> {
        let kp = k / self.b_ref;
        DMatrix::from_fn(self.x.len(), 2, |j, c| {
            let ph = -kp * (self.x[j] - self.x_ref);
            let a = if c == 0 { self.normals[j][2] } else { self.normals[j][1] };
            Complex::new(ph.cos(), ph.sin()) * a
        })
    }

    /// The normalwash of all columns: `[W(k), W_G(k)]` (the right-hand sides of one solve).
    pub fn all_normalwash(&self, k: f64) -> DMatrix<C64> {
        let w = self.normalwash(k);
        let g = self.gust_normalwash(k);
        let mut out = DMatrix::<C64>::zeros(w.nrows(), w.ncols() + 2);
        out.columns_mut(0, w.ncols()).copy_from(&w);
        out.columns_mut(w.ncols(), 2).copy_from(&g);
        out
    }

    /// From `Q_jj(k)`.
    pub fn from_qjj(&self, k: f64, qjj: &DMatrix<C64>) -> Result<GeneralizedForces, DlmError> {
        let n = self.x.len();
        if qjj.shape() != (n, n) {
            return Err(DlmError::Input {
                what: "Qjj".into(),
                message: format!("{}x{}, expected {n}x{n}", qjj.nrows(), qjj.ncols()),
            });
        }
        Ok(self.from_products(k, &(qjj * self.all_normalwash(k))))
    }

    /// From the products `Q_jj(k) · [W(k), W_G(k)]` (n × (n_modes + n_controls + 2)), e.g. from
    /// [`crate::Aic::qjj_times`] applied to [`Generalizer::all_normalwash`].
    pub fn from_products(&self, k: f64, qw: &DMatrix<C64>) -> GeneralizedForces {
        let glt = self.gl.map(|v| Complex::new(v, 0.0)).transpose();
        let q = glt * qw;
        let (nm, nc) = (self.n_modes(), self.n_controls());
        GeneralizedForces {
            k,
            qhh: q.columns(0, nm).into_owned(),
            qhc: q.columns(nm, nc).into_owned(),
            qhg: q.columns(nm + nc, 2).into_owned(),
        }
    }
}
