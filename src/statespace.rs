//! The continuous-time linear model that assembly produces and everything downstream consumes:
//! ẋ = A x + B u, y = C x + D u, with named, unit-carrying states, inputs and outputs.
//!
//! Input convention (paper Eq. 6/25): u = [v (n_ch), v̇ (n_ch), v̈ (n_ch)] over the input
//! channels: the n_c control surfaces listed in `surfaces` (v = δ), then the gust axes listed in
//! `gusts` (v = gust angle, `w_gust` = w_G/V or `v_gust` = v_G/V), in that order. Without gusts
//! this is u = [δ, δ̇, δ̈]. An actuator model upstream (see `plant`) supplies δ̇ and δ̈; the
//! plant's gust input supplies the gust angle's rate (the gust's acceleration column is zero).
//!
//! Output convention: the stability-axis perturbations u, w, q, θ, β, p, r, φ (through T_A,
//! in that order, names `u`, `w`, `q`, `theta`, `beta`, `p`, `r`, `phi`), then the elastic modal
//! coordinates and their rates under the wire protocol's names (`eta_<j>`, `eta_dot_<j>`, j from
//! 1, labelled with the case's mode name), so the artifact, recordings, exports and the plant's
//! Info all say the same; then the sensor outputs (`<sensor>_fx` …, the last
//! `n_sensor_outputs`, see `aeroplant_proto::outputs::SENSOR`). Lag states never appear as
//! outputs. State names are the model's own
//! (`xi:<mode>`, `xidot:<mode>`, `lag:<l>`).

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A named signal with its unit (SI or the case's consistent unit system).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Signal {
    pub name: String,
    pub unit: String,
    /// What the name stands for where it is positional: the case's mode name of a modal
    /// coordinate output `eta_<i>` (e.g. `E01`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

impl Signal {
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self { name: name.into(), unit: unit.into(), label: None }
    }

    /// A signal with a [`label`](Self::label).
    pub fn labelled(name: impl Into<String>, unit: impl Into<String>, label: impl Into<String>) -> Self {
        Self { name: name.into(), unit: unit.into(), label: Some(label.into()) }
    }
}

/// Trim (reference) flight condition the perturbation model is linearised about.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trim {
    pub v_m_s: f64,
    pub rho_kg_m3: f64,
    pub q_pa: f64,
    pub mach: f64,
    pub alpha0_rad: f64,
    pub theta0_rad: f64,
    pub g_m_s2: f64,
}

/// ẋ = A x + B u, y = C x + D u.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContinuousModel {
    #[serde(with = "rows")]
    pub a: DMatrix<f64>,
    #[serde(with = "rows")]
    pub b: DMatrix<f64>,
    #[serde(with = "rows")]
    pub c: DMatrix<f64>,
    #[serde(with = "rows")]
    pub d: DMatrix<f64>,
    pub states: Vec<Signal>,
    pub inputs: Vec<Signal>,
    pub outputs: Vec<Signal>,
    /// Control surface names: the first input channels.
    pub surfaces: Vec<String>,
    /// Gust axes (`w_gust`, `v_gust`): the input channels after the surfaces.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gusts: Vec<String>,
    /// The last this-many outputs are sensor outputs (the plant publishes the actual
    /// deflections before them).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub n_sensor_outputs: usize,
    /// Scenario of Table 1 (`flight-dynamics`, `full-frequency`, `quasi-steady-aeroelastic`,
    /// `aeroelastic`).
    pub scenario: String,
    pub trim: Trim,
    /// The engine's channel, when the model has one: the last of `surfaces`, named
    /// [`crate::model::THROTTLE_CHANNEL`] (see [`crate::unified::thrust`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrust: Option<ThrustInput>,
}

/// What the plant needs of the engine channel: its lag (the actuator of the channel) and the
/// trim throttle (the channel's trim command) at this model's flight condition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThrustInput {
    /// Thrust at full throttle, N.
    pub max_n: f64,
    /// Engine time constant, s.
    pub lag_s: f64,
    /// Throttle of steady flight at the model's trim, in (0, 1].
    pub trim_throttle: f64,
}

impl ContinuousModel {
    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }
    pub fn n_inputs(&self) -> usize {
        self.b.ncols()
    }
    pub fn n_outputs(&self) -> usize {
        self.c.nrows()
    }
    pub fn n_surfaces(&self) -> usize {
        self.surfaces.len()
    }
    /// Input channels: surfaces, then gust axes.
    pub fn n_channels(&self) -> usize {
        self.surfaces.len() + self.gusts.len()
    }
    /// Index of an output by name.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|s| s.name == name)
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Serialise a vector as a list.
pub mod vector {
    use nalgebra::DVector;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &DVector<f64>, s: S) -> Result<S::Ok, S::Error> {
        v.as_slice().serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DVector<f64>, D::Error> {
        let v: Vec<f64> = Deserialize::deserialize(d)?;
        Ok(DVector::from_vec(v))
    }
}

/// Serialise a matrix as a list of rows (row-major), the form numpy and JSON readers expect.
pub mod rows {
    use nalgebra::DMatrix;
    use serde::{de::Error, Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(m: &DMatrix<f64>, s: S) -> Result<S::Ok, S::Error> {
        let rows: Vec<Vec<f64>> = (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect();
        (m.nrows(), m.ncols(), rows).serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<DMatrix<f64>, D::Error> {
        let (nr, nc, rows): (usize, usize, Vec<Vec<f64>>) = Deserialize::deserialize(d)?;
        if rows.len() != nr || rows.iter().any(|r| r.len() != nc) {
            return Err(D::Error::custom(format!("matrix declared {nr}x{nc} but rows have other lengths")));
        }
        Ok(DMatrix::from_fn(nr, nc, |i, j| rows[i][j]))
    }
}
