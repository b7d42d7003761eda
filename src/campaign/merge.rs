//! The merge of a campaign's shard directories (`aeroplant campaign-merge`): [`merge`] joins
//! their tables into one, after checking that they come from the same spec (hash) and that every
//! run is there exactly once. The merged table is byte for byte the one an unsharded campaign
//! writes.

use std::path::{Path, PathBuf};

use super::runs::run_id;
use super::store::{write_atomic, Manifest, Store, RESULTS};
use super::CampaignError;

/// Ids for an error line: all of them up to 20, then how many in all.
fn id_list(ids: &[String]) -> String {
    if ids.len() <= 20 {
        ids.join(", ")
    } else {
        format!("{}, ... ({} in all)", ids[..20].join(", "), ids.len())
    }
}

/// Joins the finished campaign directories `dirs` into `out` (its `results.csv` and manifest,
/// as an unsharded campaign's directory); returns the table's path and its number of runs.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(PathBuf, usize), CampaignError> {
    let merr = |message: String| CampaignError::Merge { message };
    let first = dirs.first().ok_or_else(|| merr("no directories to merge".into()))?;
    let m0 = Manifest::read(first)?;
    let mut header: Option<String> = None;
    let mut lines: Vec<Vec<(usize, String)>> = vec![Vec::new(); m0.runs];
    let mut strays = Vec::new();
    for (d, dir) in dirs.iter().enumerate() {
        let m = Manifest::read(dir)?;
        if m.hash != m0.hash {
            return Err(merr(format!(
                "{} is a campaign of another spec (hash {}) than {} ({})",
                dir.display(),
                m.hash,
                first.display(),
                m0.hash
            )));
        }
        let p = dir.join(RESULTS);
        let text =
            std::fs::read_to_string(&p).map_err(|e| merr(format!("{}: {e} (did this shard finish?)", p.display())))?;
        let mut it = text.split_inclusive('\n');
        let h = it.next().unwrap_or_default().to_string();
        match &header {
            None => header = Some(h),
            Some(h0) if *h0 != h => {
                return Err(merr(format!("{}: another header than {}", p.display(), first.display())))
            }
            Some(_) => {}
        }
        for l in it {
            let id = super::table::run_id(l);
            let j = id.strip_prefix('r').and_then(|n| n.parse::<usize>().ok()).filter(|j| *j < m0.runs);
            match j {
                Some(j) if run_id(j, m0.runs) == id => lines[j].push((d, l.to_string())),
                _ => strays.push(format!("{id} (in {})", dir.display())),
            }
        }
    }
    if !strays.is_empty() {
        return Err(merr(format!("not runs of this campaign: {}", id_list(&strays))));
    }
    let dup: Vec<String> = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.len() > 1)
        .map(|(j, l)| {
            let ds: Vec<String> = l.iter().map(|(d, _)| dirs[*d].display().to_string()).collect();
            format!("{} (in {})", run_id(j, m0.runs), ds.join(" and "))
        })
        .collect();
    if !dup.is_empty() {
        return Err(merr(format!("runs more than once: {}", id_list(&dup))));
    }
    let missing: Vec<String> =
        lines.iter().enumerate().filter(|(_, l)| l.is_empty()).map(|(j, _)| run_id(j, m0.runs)).collect();
    if !missing.is_empty() {
        return Err(merr(format!("{} of {} runs missing: {}", missing.len(), m0.runs, id_list(&missing))));
    }
    let mut text = header.unwrap_or_default();
    for l in &lines {
        text.push_str(&l[0].1);
    }
    let store = Store::open(out, &Manifest { hash: m0.hash.clone(), runs: m0.runs, shard: None })?;
    let path = store.dir().join(RESULTS);
    write_atomic(&path, text.as_bytes())?;
    Ok((path, m0.runs))
}
