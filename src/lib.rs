//! aeroplant: unified aeroelastic and flight-dynamic plant models (Baldelli, Chen & Panza,
//! J. Aircraft 43(3), 2006), their analysis, and a real-time plant runtime.
//!
//! Data flows one way: case files ([`io`]) → validated [`model::Case`] → RFA fit ([`rfa`]) →
//! derivative substitution and assembly ([`unified`], [`axes`]) → [`statespace::ContinuousModel`]
//! → analysis ([`analysis`], [`closed_form`]) or the discretised plant ([`plant`]) driven by the
//! clock-owning [`runtime`], configured from `plant.toml` ([`config`]) and served by the daemon
//! ([`daemon`], [`transport`]; feature `transports`). [`disturbance`] generates gusts and
//! turbulence (1 − cos, Dryden, von Kármán) at the plant step. [`fmu`] describes the plant as an
//! FMI 2.0 co-simulation unit (`aeroplant fmu`; the binary is `tools/fmu`). [`campaign`] runs
//! Monte-Carlo campaigns of offline runs on every core, resumable and in shards.

pub mod analysis;
pub mod artifact;
#[cfg(feature = "transports")]
pub mod autopilot;
pub mod axes;
pub mod bench_util;
#[cfg(feature = "transports")]
pub mod bridge;
pub mod campaign;
pub mod channels;
pub mod cli;
pub mod closed_form;
pub mod config;
pub mod conventions;
#[cfg(feature = "transports")]
pub mod daemon;
pub mod defaults;
pub mod disturbance;
pub mod envelope;
pub mod fmu;
pub mod io;
pub mod model;
pub mod par;
pub mod plant;
pub mod plot;
pub mod rfa;
pub mod runtime;
pub mod spec;
pub mod statespace;
#[cfg(feature = "transports")]
pub mod transport;
pub mod unified;
