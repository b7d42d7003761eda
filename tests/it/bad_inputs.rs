//! The bad-input corpus (tests/fixtures/bad_inputs/cases.toml): every invalid file the tools
//! read — case manifests, derivative files, plant configs, OP4 files, model artifacts, a model
//! with an unstable elastic root — run through the real `aeroplant` binary. Each case must
//! exit with its status (2), print nothing on stdout and exactly one `error: ` line on stderr
//! that contains every expected substring (the file and the field / key / matrix / record).
//! Positive controls (`exit = 0`) show that the fixtures around a defect are otherwise valid.
//!
//! All cases run (in parallel) and every failure is reported together. The table itself is
//! checked too: unique ids, the minimum count per kind, and every fixture file under
//! tests/fixtures/bad_inputs/ used by some case.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::Deserialize;

/// A case must finish within this; it is killed (and fails) otherwise.
const CASE_TIMEOUT: Duration = Duration::from_secs(60);

/// Minimum number of error cases per kind.
const MIN_PER_KIND: &[(&str, usize)] = &[
    ("manifest", 6),
    ("derivatives", 6),
    ("plant-config", 6),
    ("op4", 8),
    ("artifact", 2),
    ("unstable-model", 1),
    ("gust-sensor", 4),
    ("envelope", 10),
];
const MIN_ERROR_CASES: usize = 40;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    case: Vec<Case>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    id: String,
    kind: String,
    /// Command line after `aeroplant`, split on whitespace; paths relative to the repository
    /// root; `{tmp}` is a scratch directory of the case.
    args: String,
    #[serde(default = "two")]
    exit: i32,
    /// Substrings of the one stderr line (error cases).
    #[serde(default)]
    expect: Vec<String>,
    /// Substrings of stdout (positive controls).
    #[serde(default)]
    stdout: Vec<String>,
    /// Positive controls that run with a warning: the one stderr line it must be (substrings);
    /// empty: stderr must be empty.
    #[serde(default)]
    warning: Vec<String>,
    /// Free text: what is wrong, findings.
    #[serde(default)]
    #[allow(dead_code)]
    note: Option<String>,
}

fn two() -> i32 {
    2
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn fixture_dir() -> PathBuf {
    root().join("tests/fixtures/bad_inputs")
}

fn load_table() -> Table {
    let path = fixture_dir().join("cases.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    elapsed: Duration,
    timed_out: bool,
}

fn run_case(c: &Case, scratch: &Path) -> Outcome {
    let tmp = scratch.join(c.id.replace('/', "__"));
    std::fs::create_dir_all(&tmp).unwrap();
    let args: Vec<String> = c.args.split_whitespace().map(|a| a.replace("{tmp}", &tmp.display().to_string())).collect();
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_aeroplant"))
        .args(&args)
        .current_dir(root())
        .env_remove("RUST_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn aeroplant");
    let pump = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = Vec::new();
            let _ = r.read_to_end(&mut s);
            String::from_utf8_lossy(&s).into_owned()
        })
    };
    let out = pump(Box::new(child.stdout.take().unwrap()));
    let err = pump(Box::new(child.stderr.take().unwrap()));
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break Some(s);
        }
        if start.elapsed() > CASE_TIMEOUT {
            timed_out = true;
            let _ = child.kill();
            break child.wait().ok();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Outcome {
        code: status.and_then(|s| s.code()),
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
        elapsed: start.elapsed(),
        timed_out,
    }
}

/// What is wrong with an outcome (empty: the case passes).
fn judge(c: &Case, o: &Outcome) -> Vec<String> {
    let mut bad = Vec::new();
    if o.timed_out {
        bad.push(format!("killed after {CASE_TIMEOUT:?}"));
    }
    if o.code != Some(c.exit) {
        bad.push(format!("exit status {:?}, expected {}", o.code, c.exit));
    }
    if c.exit == 0 {
        if c.warning.is_empty() {
            if !o.stderr.trim().is_empty() {
                bad.push("stderr not empty".into());
            }
        } else {
            let lines: Vec<&str> = o.stderr.lines().collect();
            if lines.len() != 1 || !lines[0].starts_with("aeroplant: warning: ") {
                bad.push(format!("expected one 'aeroplant: warning: ' line on stderr, got {} lines", lines.len()));
            }
            for s in &c.warning {
                if !o.stderr.contains(s.as_str()) {
                    bad.push(format!("warning lacks {s:?}"));
                }
            }
        }
        for s in &c.stdout {
            if !o.stdout.contains(s.as_str()) {
                bad.push(format!("stdout lacks {s:?}"));
            }
        }
        return bad;
    }
    if !o.stdout.is_empty() {
        bad.push("stdout not empty".into());
    }
    let lines: Vec<&str> = o.stderr.trim_end_matches('\n').lines().collect();
    if lines.len() != 1 {
        bad.push(format!("stderr has {} lines, expected exactly one", lines.len()));
    }
    let first = lines.first().copied().unwrap_or("");
    if !first.starts_with("error: ") {
        bad.push("stderr does not start with \"error: \"".into());
    }
    for s in ["panicked", "backtrace", "RUST_BACKTRACE"] {
        if o.stderr.contains(s) {
            bad.push(format!("stderr mentions {s:?}"));
        }
    }
    if c.expect.is_empty() {
        bad.push("no expected substrings in the table".into());
    }
    for s in &c.expect {
        if !first.contains(s.as_str()) {
            bad.push(format!("error line lacks {s:?}"));
        }
    }
    bad
}

/// Files and directories under tests/fixtures/bad_inputs/ that cases must use: every case
/// directory (a directory holding manifest.toml) and every other fixture file.
fn fixtures_to_cover() -> BTreeSet<String> {
    fn walk(dir: &Path, out: &mut BTreeSet<String>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        if dir.join("manifest.toml").is_file() {
            out.insert(rel(dir));
            return;
        }
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else {
                out.insert(rel(&p));
            }
        }
    }
    fn rel(p: &Path) -> String {
        p.strip_prefix(root()).unwrap().to_string_lossy().into_owned()
    }
    let mut out = BTreeSet::new();
    walk(&fixture_dir(), &mut out);
    // Not inputs of a case: the table, its README, the generators, and the shared OP4 files of
    // the two-mode case (read by every op4/* case and the positive control).
    for f in [
        "cases.toml",
        "README.md",
        "gen_op4.py",
        "gen_gust_sensors.py",
        "op4/common/structure.op4",
        "op4/common/aero.op4",
    ] {
        out.remove(&format!("tests/fixtures/bad_inputs/{f}"));
    }
    out
}

#[test]
fn table_is_consistent() {
    let t = load_table();
    let mut ids = BTreeSet::new();
    let mut per_kind: BTreeMap<&str, usize> = BTreeMap::new();
    for c in &t.case {
        assert!(ids.insert(c.id.as_str()), "duplicate case id {}", c.id);
        if c.exit != 0 {
            *per_kind.entry(c.kind.as_str()).or_default() += 1;
            assert_eq!(c.exit, 2, "{}: error cases exit with status 2", c.id);
            assert!(!c.expect.is_empty(), "{}: no expected substrings", c.id);
        }
    }
    let errors: usize = per_kind.values().sum();
    assert!(errors >= MIN_ERROR_CASES, "only {errors} error cases");
    for (kind, min) in MIN_PER_KIND {
        let n = per_kind.get(kind).copied().unwrap_or(0);
        assert!(n >= *min, "kind {kind}: {n} error cases, at least {min} wanted");
    }
    // Every fixture of bad_inputs/ is an argument of some case.
    let args: Vec<&str> = t.case.iter().flat_map(|c| c.args.split_whitespace()).collect();
    let unused: Vec<String> =
        fixtures_to_cover().into_iter().filter(|f| !args.iter().any(|a| a.trim_end_matches('/') == f)).collect();
    assert!(unused.is_empty(), "fixtures no case uses: {unused:#?}");
}

#[test]
fn every_bad_input_exits_2_with_one_line_naming_file_and_field() {
    let t = load_table();
    let scratch = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad_inputs");
    let _ = std::fs::remove_dir_all(&scratch);
    let start = Instant::now();
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<(usize, Outcome)>> = Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(4, |n| n.get()).clamp(1, 8);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let i = {
                    let mut n = next.lock().unwrap();
                    *n += 1;
                    *n - 1
                };
                let Some(c) = t.case.get(i) else { break };
                let o = run_case(c, &scratch);
                results.lock().unwrap().push((i, o));
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort_by_key(|(i, _)| *i);

    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, "");
    for (i, o) in &results {
        let c = &t.case[*i];
        if o.elapsed > slowest.0 {
            slowest = (o.elapsed, c.id.as_str());
        }
        let shown = if c.exit == 0 { o.stdout.lines().last().unwrap_or("") } else { o.stderr.trim_end() };
        println!("{:<44} {:<15} exit {:>4}  {shown}", c.id, c.kind, o.code.map_or("none".into(), |c| c.to_string()));
        let bad = judge(c, o);
        if !bad.is_empty() {
            failures.push(format!(
                "{} ({}): aeroplant {}\n    - {}\n    stdout: {:?}\n    stderr: {:?}",
                c.id,
                c.kind,
                c.args,
                bad.join("\n    - "),
                o.stdout,
                o.stderr
            ));
        }
    }
    println!(
        "{} cases in {:.2} s ({workers} workers); slowest {} ({:.2} s)",
        results.len(),
        start.elapsed().as_secs_f64(),
        slowest.1,
        slowest.0.as_secs_f64()
    );
    assert!(failures.is_empty(), "{} of {} cases failed:\n\n{}", failures.len(), results.len(), failures.join("\n\n"));
}
