//! Monte-Carlo campaigns (`aeroplant campaign`): one model artifact and plant config against a
//! set of runs (turbulence seeds, discrete gusts, doublets, input files; open- or closed-loop),
//! each run the `aeroplant simulate` invocation it stands for, summarised as one row per run of a
//! results table.
//!
//! The module owns what a campaign is and where its results live, not how a run is simulated
//! (the commands' simulation path, `cli::simulate`, is handed in by the command):
//! * [`spec`]: the TOML spec file, validated once into [`spec::CampaignSpec`];
//! * [`runs`]: the spec expanded into the ordered list of runs with stable ids and the
//!   `simulate` arguments each stands for, and the spec's hash;
//! * [`summary`]: a run's recording reduced to peak, time of peak, RMS and exceedance counts;
//! * [`table`]: the CSV text of the results table;
//! * [`store`]: the campaign directory (manifest with the hash, one row file per finished run,
//!   recordings, the assembled table), which is what makes a campaign resumable;
//! * [`shard`]: `--shard i/N`, and [`merge`]: the shard directories joined;
//! * [`exec`]: the runs on every core, and [`progress`]: the progress line.

pub mod exec;
pub mod merge;
pub mod progress;
pub mod runs;
pub mod shard;
pub mod spec;
pub mod store;
pub mod summary;
pub mod table;

use std::path::PathBuf;

/// A campaign's errors; each is one line naming the file, key, directory or run.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    #[error("{file}: {key}: {message}")]
    Spec { file: String, key: String, message: String },
    #[error("{file}: line {line}: {message}")]
    Toml { file: String, line: usize, message: String },
    #[error("{}: {message}", path.display())]
    Io { path: PathBuf, message: String },
    #[error("{}: holds a campaign of another spec (hash {found}, this spec's is {expected}); use another -o directory or remove this one", dir.display())]
    OtherSpec { dir: PathBuf, found: String, expected: String },
    #[error("{}: holds {found}, this run is {expected}; use another -o directory", dir.display())]
    OtherShard { dir: PathBuf, found: String, expected: String },
    #[error("{}: corrupt campaign file: {message}", path.display())]
    Corrupt { path: PathBuf, message: String },
    #[error("--shard: '{value}' is not i/N with 1 <= i <= N")]
    Shard { value: String },
    #[error("merge: {message}")]
    Merge { message: String },
    #[error("run {id}: {message}")]
    Run { id: String, message: String },
}

impl CampaignError {
    pub(crate) fn io(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        CampaignError::Io { path: path.to_path_buf(), message: e.to_string() }
    }
}
