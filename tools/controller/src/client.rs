//! The controller's flight loop over the plant daemon, on any `aeroplant_proto::client`
//! transport (zenoh or iceoryx2). Used by the `aeroplant-controller` binary and the CI test.

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};

use aeroplant_proto::client::{PlantClient, Transport};
use aeroplant_proto::{flags, Info, Mode, State};

use crate::{ControlLaw, Doublet, Gains, References, SurfaceSpec, Trajectory};

/// How to fly.
#[derive(Debug, Clone)]
pub struct FlightOptions {
    /// `Some(true)`: lockstep (refused unless the plant runs lockstep); `Some(false)`:
    /// free-running; `None`: the plant's mode.
    pub lockstep: Option<bool>,
    /// Reset the plant (to its initial condition, step 0) before the run.
    pub reset: bool,
    /// Trim deflections, rad, in the plant's surface order (empty: 0). Info does not carry them.
    pub trim_rad: Vec<f64>,
    /// Timeout of each plant interaction.
    pub timeout: Duration,
}

impl Default for FlightOptions {
    fn default() -> Self {
        Self { lockstep: None, reset: true, trim_rad: Vec::new(), timeout: Duration::from_secs(5) }
    }
}

/// A finished flight.
#[derive(Debug, Clone)]
pub struct Flight {
    /// Row k: the state of step k (relative to the start), θ_ref(k) and the command sent for it.
    pub traj: Trajectory,
    pub lockstep: bool,
    /// States with the SATURATED flag.
    pub saturated_steps: u64,
    /// OR of every state's flags.
    pub flags_seen: u32,
}

/// The plant's surfaces (limits from Info, trim as given, else the plant's own trim from
/// `Info.flight`, else 0).
pub fn surfaces(info: &Info, trim: &[f64]) -> Result<Vec<SurfaceSpec>> {
    if !trim.is_empty() && trim.len() != info.surfaces.len() {
        bail!("trim: {} values for {} surfaces", trim.len(), info.surfaces.len());
    }
    let plant_trim = info.flight.as_ref().map(|f| f.trim_deflections_rad.as_slice()).unwrap_or_default();
    let trim = if trim.is_empty() && plant_trim.len() == info.surfaces.len() { plant_trim } else { trim };
    Ok(info
        .surfaces
        .iter()
        .enumerate()
        .map(|(i, s)| SurfaceSpec {
            name: s.name.clone(),
            min_rad: s.min_rad,
            max_rad: s.max_rad,
            trim_rad: trim.get(i).copied().unwrap_or(0.0),
        })
        .collect())
}

/// Connects over `t`, binds the law to the plant's Info (outputs by name), and flies the
/// doublet for `duration_s` of simulated time.
///
/// Lockstep: for k = 0 .. n−1, the command for step k is computed from state k and sent with
/// [`PlantClient::step`], which returns state k + 1. Free-running: every newly arrived state is
/// answered with a command (latest wins on both sides); the reference follows the state's step.
pub fn fly<T: Transport>(t: T, gains: Gains, doublet: Doublet, duration_s: f64, o: &FlightOptions) -> Result<Flight> {
    let timeout = o.timeout;
    let mut c = PlantClient::connect(t, timeout).map_err(|e| anyhow!("connect: {e}"))?;
    let info = c.info().clone();
    let names: Vec<&str> = info.outputs.iter().map(|o| o.name.as_str()).collect();
    let specs = surfaces(&info, &o.trim_rad)?;
    let mut law = ControlLaw::new(gains, &names, &specs).context("binding the gains to the plant")?;
    let lockstep = o.lockstep.unwrap_or(info.mode == Mode::Lockstep);
    if lockstep && info.mode != Mode::Lockstep {
        bail!("lockstep requested, but the plant runs {:?}", info.mode);
    }
    let dt_ns = info.dt_ns;
    let dt = dt_ns as f64 * 1e-9;
    let n_steps = (duration_s * 1e9 / dt_ns as f64).round() as u64;
    let mut traj = Trajectory::new(
        info.outputs.iter().map(|o| o.name.clone()).collect(),
        info.surfaces.iter().map(|s| s.name.clone()).collect(),
        dt_ns,
    );
    let mut cmd = vec![0.0; info.surfaces.len()];
    let mut state: State =
        if o.reset { c.reset_and_wait() } else { c.latest_state(timeout) }.map_err(|e| anyhow!("first state: {e}"))?;
    let k0 = state.step_index;
    let (mut saturated_steps, mut flags_seen) = (0u64, state.flags);
    if lockstep {
        for _ in 0..n_steps {
            let k = state.step_index - k0;
            let r = References { theta_rad: doublet.value_at_step(k, dt_ns), phi_rad: 0.0 };
            law.step(&state.values, &r, dt, &mut cmd);
            traj.push(k, r.theta_rad, &state.values, &cmd);
            state = c.step(&cmd).map_err(|e| anyhow!("step {k}: {e}"))?;
            saturated_steps += u64::from(state.has(flags::SATURATED));
            flags_seen |= state.flags;
            if state.has(flags::DIVERGED) {
                bail!("the plant diverged at step {}", state.step_index);
            }
        }
    } else {
        let t_end = Instant::now() + Duration::from_secs_f64(duration_s * 4.0 + 10.0);
        let mut last_k = None;
        while state.step_index - k0 < n_steps {
            if Instant::now() > t_end {
                bail!("free-running: the plant did not reach {duration_s} s of simulated time in time");
            }
            let k = state.step_index - k0;
            if last_k != Some(k) {
                let r = References { theta_rad: doublet.value_at_step(k, dt_ns), phi_rad: 0.0 };
                law.step(&state.values, &r, dt, &mut cmd);
                traj.push(k, r.theta_rad, &state.values, &cmd);
                c.send(&cmd).map_err(|e| anyhow!("send: {e}"))?;
                last_k = Some(k);
            }
            state = c.latest_state(timeout).map_err(|e| anyhow!("state: {e}"))?;
            saturated_steps += u64::from(state.has(flags::SATURATED));
            flags_seen |= state.flags;
            if state.has(flags::DIVERGED) {
                bail!("the plant diverged at step {}", state.step_index);
            }
        }
    }
    Ok(Flight { traj, lockstep, saturated_steps, flags_seen })
}
