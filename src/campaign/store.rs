//! The campaign directory, which is what makes a campaign resumable and never leaves a corrupt
//! table:
//!
//! ```text
//! DIR/campaign.txt     the manifest: spec hash, number of runs, shard (written once)
//! DIR/rows/<id>.csv    one finished run: the table's header line and the run's line
//! DIR/runs/<id>.csv    the run's recording (`--record`), as `aeroplant simulate -o` writes it
//! DIR/results.csv      the table, assembled from rows/ in run order when every run is done
//! ```
//!
//! Every file is written to a temporary name in the same directory and renamed into place, so a
//! run killed at any moment leaves either the whole file or none: a run whose row file exists is
//! finished, any other is run again. A directory holding another spec's campaign (another
//! hash) or another shard is refused.

use std::path::{Path, PathBuf};

use super::shard::Shard;
use super::CampaignError;

/// The manifest's file name.
pub const MANIFEST: &str = "campaign.txt";
/// The finished runs' row files.
pub const ROWS_DIR: &str = "rows";
/// The recordings of `--record`.
pub const RUNS_DIR: &str = "runs";
/// The assembled table.
pub const RESULTS: &str = "results.csv";

/// What a campaign directory belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    pub hash: String,
    /// Runs of the whole campaign (all shards).
    pub runs: usize,
    /// None: every run (an unsharded or a merged campaign).
    pub shard: Option<Shard>,
}

impl Manifest {
    fn shard_text(&self) -> String {
        self.shard.map(|s| s.to_string()).unwrap_or_else(|| "all".into())
    }

    fn to_text(&self) -> String {
        format!(
            "# aeroplant campaign directory (docs/campaigns.md)\nspec_hash = {}\nruns = {}\nshard = {}\n",
            self.hash,
            self.runs,
            self.shard_text()
        )
    }

    /// Reads `DIR/campaign.txt`.
    pub fn read(dir: &Path) -> Result<Self, CampaignError> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| CampaignError::io(&path, e))?;
        let corrupt = |message: String| CampaignError::Corrupt { path: path.clone(), message };
        let get = |key: &str| {
            text.lines()
                .filter_map(|l| l.split_once('='))
                .find(|(k, _)| k.trim() == key)
                .map(|(_, v)| v.trim().to_string())
                .ok_or_else(|| corrupt(format!("no '{key}'")))
        };
        let runs = get("runs")?.parse().map_err(|_| corrupt("runs is not a count".into()))?;
        let shard = match get("shard")?.as_str() {
            "all" => None,
            s => Some(Shard::parse(s).map_err(|e| corrupt(e.to_string()))?),
        };
        Ok(Manifest { hash: get("spec_hash")?, runs, shard })
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CampaignError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let write = || -> std::io::Result<()> {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        CampaignError::io(path, e)
    })
}

/// An open campaign directory.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
}

impl Store {
    /// Opens (or starts) `dir` for `manifest`: a directory holding another hash or another
    /// shard is refused.
    pub fn open(dir: &Path, manifest: &Manifest) -> Result<Self, CampaignError> {
        std::fs::create_dir_all(dir.join(ROWS_DIR)).map_err(|e| CampaignError::io(dir, e))?;
        if dir.join(MANIFEST).exists() {
            let found = Manifest::read(dir)?;
            if found.hash != manifest.hash {
                return Err(CampaignError::OtherSpec {
                    dir: dir.to_path_buf(),
                    found: found.hash,
                    expected: manifest.hash.clone(),
                });
            }
            if found.shard != manifest.shard || found.runs != manifest.runs {
                return Err(CampaignError::OtherShard {
                    dir: dir.to_path_buf(),
                    found: format!("shard {}", found.shard_text()),
                    expected: format!("shard {}", manifest.shard_text()),
                });
            }
        } else {
            write_atomic(&dir.join(MANIFEST), manifest.to_text().as_bytes())?;
        }
        Ok(Self { dir: dir.to_path_buf() })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn row_path(&self, id: &str) -> PathBuf {
        self.dir.join(ROWS_DIR).join(format!("{id}.csv"))
    }

    /// Whether run `id` finished (its row file is there).
    pub fn is_done(&self, id: &str) -> bool {
        self.row_path(id).is_file()
    }

    /// Records run `id` as finished: its row file, the header line then the run's line.
    pub fn write_row(&self, id: &str, header: &str, line: &str) -> Result<(), CampaignError> {
        write_atomic(&self.row_path(id), format!("{header}{line}").as_bytes())
    }

    /// Where run `id`'s recording goes (its directory created).
    pub fn recording_path(&self, id: &str) -> Result<PathBuf, CampaignError> {
        let d = self.dir.join(RUNS_DIR);
        std::fs::create_dir_all(&d).map_err(|e| CampaignError::io(&d, e))?;
        Ok(d.join(format!("{id}.csv")))
    }

    /// Assembles `results.csv` from the row files of `ids`, in that order; each must have
    /// `header`. Returns its path.
    pub fn assemble<'a>(&self, ids: impl Iterator<Item = &'a str>, header: &str) -> Result<PathBuf, CampaignError> {
        let mut text = header.to_string();
        for id in ids {
            let p = self.row_path(id);
            let row = std::fs::read_to_string(&p).map_err(|e| CampaignError::io(&p, e))?;
            let line = row.strip_prefix(header).filter(|l| l.ends_with('\n') && l.matches('\n').count() == 1);
            let line = line.ok_or_else(|| CampaignError::Corrupt {
                path: p.clone(),
                message: "not the table's header and one line (remove it to run it again)".into(),
            })?;
            text.push_str(line);
        }
        let out = self.dir.join(RESULTS);
        write_atomic(&out, text.as_bytes())?;
        Ok(out)
    }
}
