//! Command-line front ends (`aeroplant analyze`, …): argument types and the human/JSON output.
//! Binaries use `anyhow`; the library's errors name files and keys.

pub mod analyze;
pub mod campaign;
pub mod dlm;
pub mod export;
pub mod fit;
pub mod flutter;
pub mod fmu;
pub mod model_args;
pub mod simulate;
pub mod study;
