//! Offline closed loop (feature `design`): the same [`ControlLaw`] against the same
//! [`DiscretePlant`] the daemon builds, without transports or clocks.
//!
//! It mirrors the daemon's lockstep loop exactly: state k (the plant outputs after k steps,
//! named as on the wire: the plant's own output names) → `law.step` → command k →
//! the runtime's command validation (`CommandProcessor::offer_lockstep`, so a command the
//! daemon would refuse is an error here) → `plant.step(held command)` → state k + 1. The
//! plant is built from the same artifact file and plant configuration as the daemon's, so the
//! trajectories are bit-identical to a lockstep run over either transport.

use std::path::Path;

use anyhow::{anyhow, bail, Result};

use aeroplant::artifact::ModelArtifact;
use aeroplant::config::{load_config, PlantSpec};
use aeroplant::plant::{DiscretePlant, StepOutcome};
use aeroplant::runtime::{dt_ns, CommandProcessor, IncomingCommand};

use crate::{ControlLaw, Doublet, Gains, References, SurfaceSpec, Trajectory};

/// The plant the daemon would build from `model` (artifact JSON) and `config` (plant.toml).
pub fn build_plant(model: &Path, config: &Path) -> Result<(DiscretePlant, PlantSpec)> {
    let art = ModelArtifact::read(model).map_err(|e| anyhow!("{e}"))?;
    let cfg = load_config(config).map_err(|e| anyhow!("{e}"))?;
    let plant = cfg.build_plant(&art.model).map_err(|e| anyhow!("{}: {e}", model.display()))?;
    Ok((plant, cfg))
}

/// The plant's outputs under their wire names (`u`, …, `eta_1`, …, `delta_<surface>`).
pub fn wire_output_names(plant: &DiscretePlant) -> Vec<String> {
    plant.outputs_signals().iter().map(|s| s.name.clone()).collect()
}

/// The plant's surfaces with limits and trim, in command order.
pub fn surface_specs(plant: &DiscretePlant) -> Vec<SurfaceSpec> {
    plant
        .surfaces()
        .iter()
        .zip(plant.actuators())
        .map(|(s, a)| SurfaceSpec { name: s.clone(), min_rad: a.limits.min, max_rad: a.limits.max, trim_rad: a.trim })
        .collect()
}

/// A finished offline run.
#[derive(Debug, Clone)]
pub struct OfflineRun {
    /// Row k: state k, θ_ref(k), command k (as [`crate::client::fly`] records).
    pub traj: Trajectory,
    /// Steps in which an actuator position or rate limit was active.
    pub saturated_steps: u64,
    /// Steps in which the law clamped a command to a position limit.
    pub clamped_commands: u64,
}

/// Runs `n_steps` lockstep steps of the closed loop from the plant's current state (reset it
/// first for a run from trim).
pub fn closed_loop(plant: &mut DiscretePlant, gains: &Gains, doublet: &Doublet, n_steps: u64) -> Result<OfflineRun> {
    closed_loop_through(plant, gains, doublet, n_steps, None)
}

/// [`closed_loop`] flying through `gust` (the plant config's turbulence and gusts, see
/// `PlantSpec::gust_input`), sampled as the daemon's runtime samples it, so a lockstep run
/// against a daemon with the same config is bit-identical.
pub fn closed_loop_through(
    plant: &mut DiscretePlant,
    gains: &Gains,
    doublet: &Doublet,
    n_steps: u64,
    mut gust: Option<&mut aeroplant::plant::GustInput>,
) -> Result<OfflineRun> {
    if let Some(g) = gust.as_deref() {
        plant.set_gust_angles(g.initial_angles());
    }
    let names = wire_output_names(plant);
    let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut law = ControlLaw::new(gains.clone(), &name_refs, &surface_specs(plant))?;
    let dt = dt_ns(plant.dt_s());
    let limits: Vec<_> = plant.actuators().iter().map(|a| a.limits).collect();
    let watchdog = aeroplant::runtime::WatchdogSettings { timeout_ns: u64::MAX, ..Default::default() };
    let mut proc = CommandProcessor::new(plant.trim_command(), &limits, watchdog, 0);
    let mut traj = Trajectory::new(names, plant.surfaces().to_vec(), dt);
    let mut y = plant.outputs().to_vec();
    let mut cmd = vec![0.0; plant.n_inputs()];
    let (mut saturated_steps, mut clamped_commands) = (0u64, 0u64);
    for k in 0..n_steps {
        let r = References { theta_rad: doublet.value_at_step(k, dt), phi_rad: 0.0 };
        law.step(&y, &r, plant.dt_s(), &mut cmd);
        clamped_commands += u64::from(law.saturated());
        traj.push(k, r.theta_rad, &y, &cmd);
        let c = IncomingCommand::new(k, k + 1, 0, &cmd);
        if let Err(e) = proc.offer_lockstep(&c, k, k * dt) {
            bail!("step {k}: the daemon would refuse this command ({e:?})");
        }
        match aeroplant::plant::step_through(plant, gust.as_deref_mut(), k, proc.held(), &mut y) {
            StepOutcome::Ok => {}
            StepOutcome::Saturated => saturated_steps += 1,
            StepOutcome::Diverged => bail!("step {k}: the plant diverged"),
            StepOutcome::InvalidInput => bail!("step {k}: invalid input"),
        }
    }
    Ok(OfflineRun { traj, saturated_steps, clamped_commands })
}
