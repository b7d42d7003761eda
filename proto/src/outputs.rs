//! Naming convention for `Info.outputs` / `State.values`. `Info.outputs` is authoritative;
//! these helpers keep the plant and its clients spelling the names the same way.
//!
//! Order: the 8 [`RIGID_BODY`] outputs, then `eta_1..eta_n` (modal coordinates), then
//! `eta_dot_1..eta_dot_n` (modal rates), then `delta_<surface>` (actual deflections, in
//! `Info.surfaces` order), then, when the model has them, the [`SENSOR`] outputs of each
//! sensor (`<sensor>_fx` …, see [`sensor`]), the gust angles (`w_gust`, `v_gust`, rad, the
//! disturbance the plant is flying through) and, for a model with the rigid-body outputs, the
//! [`TOTALS`] (trim plus perturbation: continuous while the plant's flight condition moves).
//! Mode numbers are 1-based.

/// (name, unit) of the rigid-body outputs, stability-axis perturbations, SI, in wire order.
pub const RIGID_BODY: [(&str, &str); 8] = [
    ("u", "m/s"),
    ("w", "m/s"),
    ("q", "rad/s"),
    ("theta", "rad"),
    ("beta", "rad"),
    ("p", "rad/s"),
    ("r", "rad/s"),
    ("phi", "rad"),
];

/// (name, unit, meaning) of the totals, last in wire order: the true airspeed V0 + u, the
/// angle of attack α0 + w/V0 and the pitch attitude θ0 + θ, with V0, α0, θ0 the trim of the
/// plant's flight condition now (which a schedule moves). The `delta_<surface>` outputs are
/// totals already.
pub const TOTALS: [(&str, &str, &str); 3] = [
    ("total_V_m_s", "m/s", "true airspeed, trim + perturbation"),
    ("total_alpha_rad", "rad", "angle of attack, trim + perturbation"),
    ("total_theta_rad", "rad", "pitch attitude, trim + perturbation"),
];

/// Name of modal coordinate `mode` (1-based): `eta_<mode>`.
pub fn modal_coordinate(mode: usize) -> String {
    format!("eta_{mode}")
}

/// Name of modal rate `mode` (1-based): `eta_dot_<mode>`.
pub fn modal_rate(mode: usize) -> String {
    format!("eta_dot_{mode}")
}

/// Name of the engine's command channel, after the surfaces in `Info.surfaces` when the model
/// has an engine: its command and its `delta_throttle` output are the throttle, a fraction of
/// full thrust in [0, 1] (unit `"1"`, not rad; the `*_rad` fields of its `SurfaceInfo` carry
/// that fraction).
pub const THROTTLE_CHANNEL: &str = "throttle";

/// Name of the actual deflection of `surface`: `delta_<surface>`.
pub fn surface_deflection(surface: &str) -> String {
    format!("delta_{surface}")
}

/// (quantity, unit, meaning) of the outputs of one sensor, in wire order: specific force
/// (what an accelerometer measures: acceleration minus gravity, perturbation from trim, along
/// the sensor's own body-fixed axes, which the structure rotates), angular rate (rigid-body
/// rate plus the elastic rotation rate at the point) and the elastic displacement of the point.
pub const SENSOR: [(&str, &str, &str); 9] = [
    ("fx", "m/s^2", "specific force, body x"),
    ("fy", "m/s^2", "specific force, body y"),
    ("fz", "m/s^2", "specific force, body z"),
    ("p", "rad/s", "angular rate about body x"),
    ("q", "rad/s", "angular rate about body y"),
    ("r", "rad/s", "angular rate about body z"),
    ("dx", "m", "elastic displacement, body x"),
    ("dy", "m", "elastic displacement, body y"),
    ("dz", "m", "elastic displacement, body z"),
];

/// Name of a sensor output: `<sensor>_<quantity>` (quantity from [`SENSOR`]).
pub fn sensor(sensor: &str, quantity: &str) -> String {
    format!("{sensor}_{quantity}")
}

/// Number of outputs for `n_modes` elastic modes and `n_surfaces` surfaces:
/// `8 + 2 n_modes + n_surfaces` (must be ≤ [`crate::MAX_VALUES`]).
pub const fn count(n_modes: usize, n_surfaces: usize) -> usize {
    RIGID_BODY.len().saturating_add(n_modes.saturating_mul(2)).saturating_add(n_surfaces)
}

/// The full conventional output list: rigid body, `eta_i` (unit `"1"`), `eta_dot_i`
/// (unit `"1/s"`), `delta_<surface>` (unit `"rad"`).
pub fn standard(n_modes: usize, surfaces: &[&str]) -> Vec<crate::OutputInfo> {
    let out = |name: String, unit: &str| crate::OutputInfo { name, unit: unit.to_owned(), label: None };
    let mut v = Vec::with_capacity(count(n_modes, surfaces.len()));
    v.extend(RIGID_BODY.iter().map(|(n, u)| out((*n).to_owned(), u)));
    v.extend((1..=n_modes).map(|i| out(modal_coordinate(i), "1")));
    v.extend((1..=n_modes).map(|i| out(modal_rate(i), "1/s")));
    v.extend(surfaces.iter().map(|s| out(surface_deflection(s), "rad")));
    v
}
