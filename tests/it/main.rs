//! The integration tests, one binary: each former test file is a module here, and the daemon /
//! transport helpers live once in [`harness`]. One binary links zenoh, iceoryx2 and faer once
//! instead of once per file (link time and `target/` size), and the test threads share one
//! pool. `tests/plant_alloc.rs` stays a binary of its own: it installs a counting global
//! allocator, which would count every other test's allocations too.
//!
//! Run one group with a filter, e.g. `cargo test --test it reliability::`.

mod autopilot;
mod bad_aero;
mod bad_cases;
mod bad_inputs;
mod campaign;
mod cli_analyze;
mod core_closed_form;
mod daemon_cli;
mod daemon_loopback;
mod daemon_python;
mod defaults;
mod dlm;
mod docs;
mod envelope;
mod envelope_runtime;
mod export_npz;
mod exposure;
mod fit_default;
mod flutter;
mod fmu;
mod foxglove;
mod gust_sensors;
mod harness;
mod imports;
mod op4;
mod plant_batch;
mod plant_discrete;
mod plant_kernels;
mod python_venv;
mod reliability;
mod rfa;
mod runtime_commands;
mod runtime_config;
mod runtime_modes;
mod runtime_record;
mod textbook_navion;
mod thrust;
mod transfer_identity;
mod transport_conformance;
mod typical_section;
