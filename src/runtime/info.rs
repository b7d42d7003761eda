//! The plant as the protocol's `Info` describes it (id, step, surfaces with their limits, named
//! outputs with units, unstable roots): built once from a [`DiscretePlant`], so the transports'
//! Info, the recordings' `info` channel and the live view's `info` channel are the same document.

use aeroplant_proto::{Info, Mode, OutputInfo, SurfaceInfo, UnstableModeInfo, PROTOCOL_VERSION};

use crate::plant::DiscretePlant;
use crate::statespace::Signal;

/// One output as the protocol lists it (name, unit, label: the model's own).
pub fn output_info(s: &Signal) -> OutputInfo {
    OutputInfo { name: s.name.clone(), unit: s.unit.clone(), label: s.label.clone() }
}

/// The plant's outputs as the protocol lists them.
pub fn output_infos(plant: &DiscretePlant) -> Vec<OutputInfo> {
    plant.outputs_signals().iter().map(output_info).collect()
}

/// The protocol `Info` of `plant` run as `plant_id` in `mode`, model hash `model_hash` (no fit
/// summary: the caller adds the artifact's).
pub fn protocol_info(plant: &DiscretePlant, plant_id: &str, mode: Mode, model_hash: &str) -> Info {
    let dt_ns = super::dt_ns(plant.dt_s());
    Info {
        plant_id: plant_id.to_string(),
        protocol_version: PROTOCOL_VERSION,
        model_hash: model_hash.to_string(),
        dt_s: plant.dt_s(),
        dt_ns,
        rate_hz: 1.0 / plant.dt_s(),
        mode,
        surfaces: plant
            .surfaces()
            .iter()
            .zip(plant.actuators())
            .enumerate()
            .map(|(i, (s, a))| SurfaceInfo {
                name: s.clone(),
                unit: if plant.combined().throttle == Some(i) { "1" } else { "rad" }.into(),
                min_rad: a.limits.min,
                max_rad: a.limits.max,
                rate_limit_rad_s: a.limits.rate,
            })
            .collect(),
        outputs: output_infos(plant),
        n_states: plant.n_states() as u64,
        fit: None,
        unstable_modes: plant
            .unstable_modes()
            .iter()
            .map(|m| UnstableModeInfo {
                name: m.name.clone(),
                re_per_s: m.re_per_s,
                im_rad_s: m.im_rad_s,
                time_to_double_s: m.time_to_double_s,
            })
            .collect(),
        flight: None,
    }
}
