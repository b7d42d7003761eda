//! The discrete-time plant: actuators + assembled aeroelastic model, exactly discretised, and
//! an allocation-free stepper.
//!
//! Owns the numerics of one step and nothing else: **the plant must not read a clock, sleep,
//! log, allocate in `step`, or do I/O.** Time, pacing, threads, commands, recording and
//! transports belong to [`crate::runtime`], which drives a [`DiscretePlant`].
//!
//! * [`actuator`]: per-surface actuator dynamics (third order by default, second order as an
//!   option), limits and the saturation of the discrete actuator state.
//! * [`batch`]: [`batch::BatchPlant`], K runs of one discrete model stepped together.
//! * [`discrete`]: the combined continuous system (input δ_cmd), balanced block-exponential ZOH,
//!   spectral-radius check, [`DiscretePlant::step`], reset, initial conditions, divergence guard.
//! * [`kernels`]: the mat-vec kernels of a step (baseline, AVX2 + FMA, AVX-512), chosen once
//!   per plant at run time, and the rounding bound they agree to.
//! * [`synthetic`]: deterministic synthetic models with the real output names (tests, bench).

pub mod actuator;
pub mod batch;
pub mod discrete;
pub mod gust_input;
pub mod kernels;
pub mod stability;
pub mod synthetic;

pub use actuator::{ActuatorDynamics, ActuatorLimits, ActuatorSpec};
pub use discrete::{
    combine, eigenvalues_balanced, spectral_radius, zoh, ActuatorInfo, CombinedSystem, DiscretePlant, IcError,
    PlantError, PlantInfo, PlantOptions, StepOutcome,
};
pub use gust_input::{step_through, GustInput, GustInputError};
