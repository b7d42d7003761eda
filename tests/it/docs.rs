//! The user documentation against the code: README.md's Commands and Layout tables, the help
//! strings' defaults, and the numbers and options `docs/fitting.md` names. Nothing here assembles
//! a model: the checks read files and run `aeroplant help` / `aeroplant <command> --help`.
//!
//! The rules (each check is a function returning its findings; the tests at the end also run
//! them on copies of the documents with a known defect, so none of them can pass vacuously):
//!
//! * **Commands.** Every subcommand `aeroplant help` lists has a row in README.md's
//!   `## Commands` table whose first cell starts with `` `aeroplant <command> ``. Every flag the
//!   row shows (`--long`, `-x`) is a flag of that command. Every flag of the command (its
//!   `--help`, less `--help` / `--version`) is documented where a user finds it: its `--long`
//!   appears in README.md, in one of `docs/*.md`, or in a document the command's row links (a
//!   backticked `*.md` path or a directory with a `README.md`, e.g. `tools/foxglove/`); a flag
//!   with a short form is also documented by that `-x` in its row. Source comments do not count.
//! * **Layout.** README.md's `## Layout` table names every top-level entry of `src/` (files as
//!   `name.rs`, directories as `name/`, in the `src/` row or as `src/<name>` in any row), every
//!   directory of `tools/` (`name/…` in the `tools/` row or `tools/<name>` in any row), every
//!   `docs/*.md` (in the `docs/` row), and `.ci/`; and every path it names exists.
//! * **Defaults.** Help that restates a default says the code's value. A flag with a clap
//!   `default_value` / `default_value_t` (found in the sources of the commands' arguments) shows
//!   clap's `[default: X]`; any other "default X" / "default: X" in its help must be that X.
//!   A flag without a clap default whose help states one ("Default: all", a hand-written
//!   `[default: roger]`) is listed in [`stated_default`] with the code's value (the model
//!   options' defaults from `ModelOptions::validate`, the zenoh and iceoryx2 defaults, ...), or
//!   as descriptive ("Default: the case's V"); a default phrase on a flag not listed there fails,
//!   so a new one gets a check.
//! * **Fitting notes.** The lag counts, margins and gate thresholds `docs/fitting.md` (and the
//!   README's fit section) state are the code's constants, each `--lag-rule` value they show is
//!   accepted, and they promise no optimisation of a given lag rule that no flag can ask for.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use aeroplant::cli::model_args::ModelArgs;
use aeroplant::rfa::policy::DEFAULT_K_MARGIN;
use aeroplant::rfa::FitMethod;
use aeroplant::spec::{ModelOptions, DEFAULT_MIN_STATE_STATES, DEFAULT_ROGER_LAGS, GATED_LAG_COUNTS};
use aeroplant::unified::aeroelastic::ElasticSelection;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn assert_none(what: &str, problems: Vec<String>) {
    assert!(problems.is_empty(), "{what} drifted from the code:\n  {}", problems.join("\n  "));
}

// ---------------------------------------------------------------------------------------------
// Markdown.

/// The text of the section whose heading line is `heading`, up to the next heading of the same
/// or a higher level (lines inside fenced blocks are not headings).
fn section<'a>(doc: &'a str, heading: &str) -> &'a str {
    let level = heading.chars().take_while(|c| *c == '#').count();
    let (mut start, mut offset, mut fenced) = (None, 0, false);
    for l in doc.split_inclusive('\n') {
        if l.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced && l.starts_with('#') {
            let lv = l.chars().take_while(|c| *c == '#').count();
            match start {
                None if l.trim_end() == heading => start = Some(offset + l.len()),
                Some(s) if lv <= level => return &doc[s..offset],
                _ => {}
            }
        }
        offset += l.len();
    }
    &doc[start.unwrap_or_else(|| panic!("no section '{heading}'"))..]
}

/// The cells of a table line (`\|` is a bar inside a cell).
fn cells(line: &str) -> Vec<String> {
    let l = line.trim();
    let l = l.strip_prefix('|').unwrap_or(l);
    let l = l.strip_suffix('|').unwrap_or(l);
    l.replace("\\|", "\u{0}").split('|').map(|c| c.trim().replace('\u{0}', "|")).collect()
}

/// The body rows of the first table of `text`.
fn table_rows(text: &str) -> Vec<Vec<String>> {
    let lines: Vec<&str> = text.lines().skip_while(|l| !l.trim_start().starts_with('|')).collect();
    lines.iter().skip(2).take_while(|l| l.trim_start().starts_with('|')).map(|l| cells(l)).collect()
}

/// The backticked spans of `text`.
fn ticked(text: &str) -> Vec<&str> {
    text.split('`').skip(1).step_by(2).collect()
}

fn flag_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '-' || c == '_'
}

/// The `--long` flags written in `text`.
fn long_flags(text: &str) -> BTreeSet<String> {
    let b: Vec<char> = text.chars().collect();
    let mut out = BTreeSet::new();
    for i in 0..b.len().saturating_sub(2) {
        if b[i] == '-' && b[i + 1] == '-' && b[i + 2].is_ascii_lowercase() && (i == 0 || !flag_char(b[i - 1])) {
            let name: String = b[i + 2..].iter().take_while(|c| flag_char(**c)).collect();
            out.insert(format!("--{}", name.trim_end_matches('-')));
        }
    }
    out
}

/// The `-x` short flags written in `text` (a dash after a space, `[`, `(` or a backtick, one
/// letter, then no further letter or digit).
fn short_flags(text: &str) -> BTreeSet<char> {
    let b: Vec<char> = text.chars().collect();
    let mut out = BTreeSet::new();
    for i in 1..b.len().saturating_sub(1) {
        let before = matches!(b[i - 1], ' ' | '[' | '(' | '`');
        let after = b.get(i + 2).is_none_or(|c| !flag_char(*c));
        if b[i] == '-' && before && b[i + 1].is_ascii_alphabetic() && after {
            out.insert(b[i + 1]);
        }
    }
    out
}

/// Whether `text` writes the flag `--name` (not as the start of a longer flag).
fn mentions(text: &str, flag: &str) -> bool {
    text.match_indices(flag).any(|(i, _)| {
        let before_ok = text[..i].chars().next_back().is_none_or(|c| !flag_char(c));
        let after_ok = text[i + flag.len()..].chars().next().is_none_or(|c| !flag_char(c));
        before_ok && after_ok
    })
}

// ---------------------------------------------------------------------------------------------
// The command line, as `--help` shows it.

#[derive(Debug, Clone)]
struct Flag {
    long: String,
    short: Option<char>,
    /// The help text, whitespace collapsed (clap's `[default: X]` included).
    help: String,
}

fn aeroplant_help(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant")).args(args).output().expect("run aeroplant");
    assert!(out.status.success(), "aeroplant {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("UTF-8 help")
}

fn collapse(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The subcommands of `aeroplant help` (its `Commands:` list, less `help`).
fn parse_commands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| l.trim() != "Commands:")
        .skip(1)
        .take_while(|l| l.starts_with(' '))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// The flags of an `Options:` section (short `-h` or long `--help` format).
fn parse_flags(help: &str) -> Vec<Flag> {
    let mut out: Vec<Flag> = Vec::new();
    for l in help.lines().skip_while(|l| l.trim() != "Options:").skip(1) {
        if !l.is_empty() && !l.starts_with(' ') {
            break; // the next section
        }
        let indent = l.len() - l.trim_start().len();
        let t = l.trim_start();
        if indent <= 6 && t.starts_with('-') {
            let (names, rest) = t.split_once("  ").unwrap_or((t, ""));
            let mut short = None;
            let mut long = None;
            for w in names.split([',', ' ']).filter(|w| !w.is_empty()) {
                if let Some(n) = w.strip_prefix("--") {
                    long = Some(format!("--{n}"));
                } else if let Some(c) = w.strip_prefix('-').filter(|c| c.len() == 1) {
                    short = c.chars().next();
                }
            }
            let long = long.unwrap_or_else(|| panic!("option line without a long flag: '{l}'"));
            out.push(Flag { long, short, help: collapse(rest) });
        } else if let Some(f) = out.last_mut() {
            f.help = collapse(&format!("{} {t}", f.help));
        }
    }
    out.retain(|f| f.long != "--help" && f.long != "--version");
    out
}

/// Every subcommand with its flags.
fn cli() -> Vec<(String, Vec<Flag>)> {
    let cmds = parse_commands(&aeroplant_help(&["help"]));
    assert!(cmds.len() >= 10, "aeroplant help lists {cmds:?}");
    cmds.into_iter()
        .map(|c| {
            let flags = parse_flags(&aeroplant_help(&[&c, "--help"]));
            (c, flags)
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// README: Commands.

/// (command, row text) of the `## Commands` table.
fn command_rows(readme: &str) -> Vec<(String, String)> {
    table_rows(section(readme, "## Commands"))
        .into_iter()
        .filter_map(|r| {
            let cmd = r[0].strip_prefix("`aeroplant ")?;
            let name: String =
                cmd.chars().take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '-').collect();
            Some((name, r.join(" | ")))
        })
        .collect()
}

/// The documents a row links: backticked `*.md` files and directories with a README.md.
fn linked_docs(row: &str, root: &Path) -> Vec<PathBuf> {
    ticked(row)
        .into_iter()
        .filter_map(|t| {
            let p = root.join(t);
            if t.ends_with(".md") && p.is_file() {
                Some(p)
            } else if p.is_dir() && p.join("README.md").is_file() {
                Some(p.join("README.md"))
            } else {
                None
            }
        })
        .collect()
}

/// Findings of the Commands table against `cli`; `docs` are the texts a flag may be documented
/// in besides the row and what it links (README.md, docs/*.md).
fn command_problems(readme: &str, docs: &[String], cli: &[(String, Vec<Flag>)], root: &Path) -> Vec<String> {
    let rows = command_rows(readme);
    let mut out = Vec::new();
    for (cmd, flags) in cli {
        let Some((_, row)) = rows.iter().find(|(c, _)| c == cmd) else {
            out.push(format!("`aeroplant {cmd}` has no row in README.md's Commands table"));
            continue;
        };
        for f in long_flags(row) {
            if !flags.iter().any(|g| g.long == f) {
                out.push(format!(
                    "README row of `aeroplant {cmd}` shows {f}, which `aeroplant {cmd} --help` does not have"
                ));
            }
        }
        for s in short_flags(row) {
            if !flags.iter().any(|g| g.short == Some(s)) {
                out.push(format!(
                    "README row of `aeroplant {cmd}` shows -{s}, which `aeroplant {cmd} --help` does not have"
                ));
            }
        }
        let linked: Vec<String> = linked_docs(row, root).iter().map(|p| std::fs::read_to_string(p).unwrap()).collect();
        for f in flags {
            let by_short = f.short.is_some_and(|s| short_flags(row).contains(&s));
            let found = by_short || mentions(row, &f.long) || docs.iter().chain(&linked).any(|d| mentions(d, &f.long));
            if !found {
                out.push(format!(
                    "{} of `aeroplant {cmd}` ({}) is documented nowhere: not in its README row, README.md, docs/*.md \
                     or a document the row links",
                    f.long, f.help
                ));
            }
        }
    }
    for (cmd, _) in &rows {
        if !cli.iter().any(|(c, _)| c == cmd) {
            out.push(format!(
                "README's Commands table has a row for `aeroplant {cmd}`, which `aeroplant help` does not list"
            ));
        }
    }
    out
}

/// README.md and every docs/*.md.
fn user_docs() -> Vec<String> {
    let mut v = vec![read("README.md")];
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    files.sort();
    v.extend(files.iter().map(|p| std::fs::read_to_string(p).unwrap()));
    v
}

// ---------------------------------------------------------------------------------------------
// README: Layout.

/// Names of the entries of `dir` (directories with a trailing `/`), hidden ones left out.
fn entries(dir: &Path, dirs_only: bool) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap())
        .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
        .filter(|e| !dirs_only || e.path().is_dir())
        .map(|e| {
            let n = e.file_name().to_string_lossy().to_string();
            if e.path().is_dir() {
                n + "/"
            } else {
                n
            }
        })
        .collect();
    v.sort();
    v
}

/// Whether some file or directory under `dir` has a path ending in `tail`.
fn exists_below(dir: &Path, tail: &str) -> bool {
    let tail = tail.trim_end_matches('/');
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .any(|p| p.to_string_lossy().ends_with(&format!("/{tail}")) || (p.is_dir() && exists_below(&p, tail)))
}

/// Findings of the Layout table: `src` are the entries of src/, `tools` the directories of
/// tools/, `docs` the files of docs/ (as [`entries`] names them).
fn layout_problems(readme: &str, src: &[String], tools: &[String], docs: &[String], root: &Path) -> Vec<String> {
    let rows = table_rows(section(readme, "## Layout"));
    let mut out = Vec::new();
    let all: String = rows.iter().map(|r| r.join(" | ")).collect::<Vec<_>>().join("\n");
    let row_of = |path: &str| rows.iter().find(|r| r[0] == format!("`{path}`")).map(|r| r.join(" | "));
    let (src_row, tools_row) = (row_of("src/").unwrap_or_default(), row_of("tools/").unwrap_or_default());
    let docs_row = row_of("docs/").unwrap_or_default();
    if src_row.is_empty() || tools_row.is_empty() || docs_row.is_empty() {
        out.push("README's Layout table has no `src/`, `tools/` or `docs/` row".to_string());
    }
    for d in docs.iter().filter(|d| d.ends_with(".md")) {
        if !ticked(&docs_row).contains(&d.as_str()) {
            out.push(format!("docs/{d} is not in README.md's Layout table"));
        }
    }
    let all_ticked: Vec<&str> = ticked(&all);
    for e in src {
        let bare = e.trim_end_matches('/');
        let named = ticked(&src_row).contains(&e.as_str())
            || all_ticked.iter().any(|t| *t == format!("src/{e}") || *t == format!("src/{bare}"));
        if !named {
            out.push(format!("src/{e} is not in README.md's Layout table"));
        }
    }
    for e in tools {
        let named = ticked(&tools_row).iter().any(|t| t.starts_with(e.as_str()))
            || all_ticked.iter().any(|t| t.starts_with(&format!("tools/{e}")));
        if !named {
            out.push(format!("tools/{e} is not in README.md's Layout table"));
        }
    }
    if !all_ticked.contains(&".ci/") {
        out.push(".ci/ is not in README.md's Layout table".to_string());
    }
    for r in &rows {
        let p = r[0].trim_matches('`');
        if !root.join(p).exists() {
            out.push(format!("README's Layout table names `{p}`, which does not exist"));
        }
    }
    for t in ticked(&src_row) {
        if (t.ends_with(".rs") || (t.ends_with('/') && t != "src/")) && !exists_below(&root.join("src"), t) {
            out.push(format!("README's Layout row `src/` names `{t}`, which is nowhere under src/"));
        }
    }
    for t in ticked(&tools_row) {
        if t.contains('/') && t != "tools/" && !root.join("tools").join(t).exists() {
            out.push(format!("README's Layout row `tools/` names `{t}`, which is not under tools/"));
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Defaults in help strings.

/// One argument field of the sources: its flag, doc comment and whether clap has a default.
struct SourceArg {
    flag: String,
    doc: String,
    clap_default: bool,
}

/// The `#[arg(...)]` fields of a Rust source: doc comment, attribute, field name.
fn source_args(src: &str) -> Vec<SourceArg> {
    let (mut doc, mut attr) = (Vec::<String>::new(), None::<String>);
    let mut out = Vec::new();
    for l in src.lines().map(str::trim) {
        if let Some(d) = l.strip_prefix("///") {
            doc.push(d.trim().to_string());
        } else if l.starts_with("#[arg(") {
            attr = Some(l.to_string());
        } else if l.starts_with("#[") {
            // Another attribute (`#[command(flatten)]`, ...): keep collecting.
        } else {
            let field = l.strip_prefix("pub ").unwrap_or(l);
            if let (Some(a), Some((name, _))) = (&attr, field.split_once(':')) {
                if name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_') && a.contains("long")
                {
                    let long = a
                        .split("long = \"")
                        .nth(1)
                        .and_then(|s| s.split('"').next())
                        .map_or_else(|| name.replace('_', "-"), str::to_string);
                    out.push(SourceArg {
                        flag: format!("--{long}"),
                        doc: collapse(&doc.join(" ")),
                        clap_default: a.contains("default_value"),
                    });
                }
            }
            doc.clear();
            attr = None;
        }
    }
    out
}

/// The sources of the commands' arguments.
fn argument_sources() -> Vec<SourceArg> {
    let mut files =
        ["src/main.rs", "src/daemon.rs", "src/bridge/args.rs", "src/autopilot/args.rs"].map(String::from).to_vec();
    let mut cli: Vec<String> =
        entries(&root().join("src/cli"), false).into_iter().map(|f| format!("src/cli/{f}")).collect();
    files.append(&mut cli);
    files.iter().flat_map(|f| source_args(&read(f))).collect()
}

/// The values the "default X" / "default: X" / "[default: X]" phrases of `text` name (the
/// word after them, without a trailing `.`); "defaults" is no such phrase.
fn default_phrases(text: &str) -> Vec<String> {
    let lower = text.to_ascii_lowercase(); // same byte offsets as `text`
    let mut out = Vec::new();
    for (i, _) in lower.match_indices("default") {
        let rest = &text[i + "default".len()..];
        if rest.starts_with(|c: char| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let rest = rest.trim_start_matches(':').trim_start();
        let v: String = rest.chars().take_while(|c| !c.is_whitespace() && !",;)]".contains(*c)).collect();
        out.push(v.trim_end_matches('.').to_string());
    }
    out
}

/// clap's own `[default: X]` of a help text (the last such bracket).
fn clap_default(help: &str) -> Option<String> {
    let i = help.rfind("[default: ")?;
    Some(help[i + "[default: ".len()..].split(']').next()?.to_string())
}

/// How a default stated in the help of a flag without a clap default is checked.
enum Stated {
    /// The phrase's value must be this (the code's).
    Value(String),
    /// A check of the whole help text against the code.
    Check(fn(&str) -> Result<(), String>),
    /// The phrase describes the default in words ("the case's V"); nothing to compare.
    Described,
}

fn model_defaults() -> aeroplant::spec::ModelSpec {
    ModelOptions::default().validate().expect("the default model options validate")
}

/// `--lags`: the gate's count range (every command fits through the gate), the count of a given
/// rule, the minimum-state count.
/// `campaign --batch`: the per-job-count default of `defaults::campaign_batch_runs`.
fn check_campaign_batch(help: &str) -> Result<(), String> {
    let (one, more) = (aeroplant::defaults::campaign_batch_runs(1), aeroplant::defaults::campaign_batch_runs(2));
    let want = format!("Default: {one} with one job, {more} with more");
    if help.contains(&want) {
        Ok(())
    } else {
        Err(format!("the code's default is {one} runs with one job and {more} with more; the help lacks '{want}'"))
    }
}

fn check_lags(help: &str) -> Result<(), String> {
    let (lo, hi) = (GATED_LAG_COUNTS[0], GATED_LAG_COUNTS[GATED_LAG_COUNTS.len() - 1]);
    let want = [
        format!("Roger {lo}–{hi}"),
        "fit gate".to_string(),
        format!("{DEFAULT_ROGER_LAGS} with --lag-rule"),
        format!("minimum-state {DEFAULT_MIN_STATE_STATES}"),
    ];
    let missing: Vec<&String> = want.iter().filter(|w| !help.contains(w.as_str())).collect();
    if missing.is_empty() {
        Ok(())
    } else {
        Err(format!("the code's lag counts are {want:?}; the help lacks {missing:?}"))
    }
}

fn check_run_config(help: &str) -> Result<(), String> {
    let (_, file) = aeroplant::daemon::load_run_config(None, &aeroplant::config::Overrides::default())
        .map_err(|e| format!("loading the default configuration: {e}"))?;
    let stated = default_phrases(help).into_iter().next().unwrap_or_default();
    match file {
        Some(f) if f == root().join(&stated) => Ok(()),
        other => Err(format!("help says '{stated}'; `aeroplant run` without --config loads {other:?}")),
    }
}

/// The check of the default stated by the help of `cmd`'s `flag`, which has no clap default.
fn stated_default(cmd: &str, flag: &str) -> Option<Stated> {
    let spec = model_defaults();
    Some(match (cmd, flag) {
        (_, "--scenario") => Stated::Value(spec.scenario.name().to_string()),
        (_, "--elastic") => {
            Stated::Value(if matches!(spec.elastic, ElasticSelection::All) { "all" } else { "?" }.into())
        }
        (_, "--fit") => Stated::Value(match spec.fit.method {
            FitMethod::Roger => "roger".into(),
            FitMethod::MinimumState { .. } => "minimum-state".into(),
        }),
        (_, "--fit-k-margin") => Stated::Value(spec.physics.expect("a physics fit by default").k_margin.to_string()),
        (_, "--lags") => Stated::Check(check_lags),
        (_, "--lag-rule" | "--fit-k-max" | "--v-min" | "--mach-set") => Stated::Described,
        ("run", "--zenoh-listen") => Stated::Value(aeroplant::transport::zenoh::DEFAULT_LISTEN.to_string()),
        ("run", "--iox2-prefix") => Stated::Value(
            String::from_utf8_lossy(iceoryx2::config::Config::default().global.prefix.as_bytes_const()).into(),
        ),
        ("run", "--config") => Stated::Check(check_run_config),
        ("run", "--model") => Stated::Described,
        ("simulate" | "fmu", "--config") => Stated::Described,
        ("fit", "--entries") => Stated::Described,
        ("flutter", "--density" | "--true-speed") => Stated::Described,
        ("foxglove", "--config" | "--plant-id" | "--zenoh-connect") => Stated::Described,
        ("dlm", "--mach" | "--k" | "--x-cg" | "--output") => Stated::Described,
        ("campaign", "--output" | "--jobs") => Stated::Described,
        ("campaign", "--batch") => Stated::Check(check_campaign_batch),
        _ => return None,
    })
}

/// Findings of the defaults stated in the help of `cli`'s flags; `sources` say which flags have
/// a clap default.
fn default_problems(cli: &[(String, Vec<Flag>)], sources: &[SourceArg]) -> Vec<String> {
    let mut out = Vec::new();
    let mut seen_clap_defaults = BTreeSet::new();
    for (cmd, flags) in cli {
        for f in flags {
            // The source field of this flag: same flag, help starting with its doc comment's
            // first words (up to five, before any "default"; clap drops a final period).
            let src = sources.iter().find(|a| {
                let words: Vec<&str> = a.doc.split(' ').collect();
                let n = words.iter().position(|w| w.to_lowercase().contains("default")).unwrap_or(words.len());
                let start = words[..n.clamp(1, 5).min(words.len())].join(" ");
                a.flag == f.long && !a.doc.is_empty() && f.help.starts_with(start.trim_end_matches('.'))
            });
            let has_clap_default = src.is_some_and(|a| a.clap_default);
            let phrases = default_phrases(&f.help);
            if has_clap_default {
                seen_clap_defaults.insert(f.long.clone());
                let Some(x) = clap_default(&f.help) else {
                    out.push(format!("{} of `aeroplant {cmd}` has a clap default but shows no [default: …]", f.long));
                    continue;
                };
                // Every phrase but clap's own bracket (the last one) must name X.
                for p in &phrases[..phrases.len() - 1] {
                    if *p != x {
                        out.push(format!(
                            "{} of `aeroplant {cmd}`: help says default '{p}', clap's default is '{x}'",
                            f.long
                        ));
                    }
                }
            } else if !phrases.is_empty() {
                match stated_default(cmd, &f.long) {
                    None => out.push(format!(
                        "{} of `aeroplant {cmd}` states a default ('{}') this test does not check: add it to \
                         stated_default",
                        f.long, f.help
                    )),
                    Some(Stated::Value(v)) => {
                        if phrases[0] != v {
                            out.push(format!(
                                "{} of `aeroplant {cmd}`: help says default '{}', the code's is '{v}'",
                                f.long, phrases[0]
                            ));
                        }
                    }
                    Some(Stated::Check(check)) => {
                        if let Err(e) = check(&f.help) {
                            out.push(format!("{} of `aeroplant {cmd}`: {e}", f.long));
                        }
                    }
                    Some(Stated::Described) => {}
                }
            }
        }
    }
    for a in sources.iter().filter(|a| a.clap_default) {
        if !seen_clap_defaults.contains(&a.flag) {
            out.push(format!("{} has a clap default in the sources but no command's help shows it", a.flag));
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// docs/fitting.md and the README's fit section.

/// `x` as the docs write a fraction in percent: 0.005 → "0.5 %".
fn percent(x: f64) -> String {
    format!("{} %", (x * 1000.0).round() / 10.0)
}

/// Findings of the numbers and `--lag-rule` values of the fitting notes (`fitting` is
/// docs/fitting.md, `readme` README.md).
fn fitting_problems(fitting: &str, readme: &str) -> Vec<String> {
    let (fitting, readme) = (&collapse(fitting), &collapse(readme));
    let mut out = Vec::new();
    let want = |doc: &str, name: &str, text: String, out: &mut Vec<String>| {
        if !doc.contains(&collapse(&text)) {
            out.push(format!("{name} does not say '{text}' (the code's value)"));
        }
    };
    let (lo, hi) = (GATED_LAG_COUNTS[0], GATED_LAG_COUNTS[GATED_LAG_COUNTS.len() - 1]);
    want(fitting, "docs/fitting.md", format!("For each count n = {lo} … {hi}"), &mut out);
    want(fitting, "docs/fitting.md", format!("`k_needed = {DEFAULT_K_MARGIN} · ω_max · b / V_min`"), &mut out);
    want(fitting, "docs/fitting.md", format!("state count ({DEFAULT_MIN_STATE_STATES} unless `--lags`)"), &mut out);
    want(fitting, "docs/fitting.md", "`aeroplant fit` reports exactly this fit".to_string(), &mut out);
    want(readme, "README.md", format!("the lag count ({lo}–{hi}) chosen by the **fit gate**"), &mut out);
    let g = aeroplant::analysis::gate::GateSettings::default();
    let thresholds = format!(
        "root {}, crossing {}, response {}",
        percent(g.max_root_error),
        percent(g.max_crossing_error),
        percent(g.max_response_error)
    );
    want(fitting, "docs/fitting.md", format!("Thresholds: {thresholds}."), &mut out);
    want(readme, "README.md", format!("({thresholds})"), &mut out);

    // `--lag-rule a|b|...` as the notes show it: each value accepted; and no promise of an
    // optimisation of a given rule unless some flag can ask for one.
    let can_optimise_a_rule = [false, true].iter().any(|&no| {
        let a = ModelArgs { lag_rule: Some("zaero".into()), no_lag_optimisation: no, ..ModelArgs::default() };
        a.spec().expect("--lag-rule zaero validates").physics.is_some_and(|p| p.optimise)
    });
    for (name, doc) in [("docs/fitting.md", fitting), ("README.md", readme)] {
        for (i, _) in doc.match_indices("`--lag-rule ") {
            let rest = &doc[i + "`--lag-rule ".len()..];
            let values = &rest[..rest.find('`').expect("closing backtick")];
            for v in values.split('|') {
                let v = if v.contains('γ') { "0.1,0.3".to_string() } else { v.to_string() };
                let a = ModelArgs { lag_rule: Some(v.clone()), ..ModelArgs::default() };
                if let Err(e) = a.spec() {
                    out.push(format!("{name}: `--lag-rule {values}` shows '{v}', which the code refuses: {e}"));
                }
            }
            let after = &rest[values.len() + 1..];
            if let Some(paren) = after.strip_prefix(" (").and_then(|p| p.split(')').next()) {
                let promises = paren.contains("unless") || (paren.contains("optimised") && !paren.contains("not"));
                if promises && !can_optimise_a_rule {
                    out.push(format!(
                        "{name}: `--lag-rule {values}` ({paren}): no flag optimises the roots of a given rule"
                    ));
                }
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The tests.

#[test]
fn commands_table_is_the_cli() {
    let cli = cli();
    assert_none("README.md's Commands table", command_problems(&read("README.md"), &user_docs(), &cli, &root()));
}

#[test]
fn layout_table_names_every_entry() {
    let src = entries(&root().join("src"), false);
    let tools = entries(&root().join("tools"), true);
    let docs = entries(&root().join("docs"), false);
    assert_none("README.md's Layout table", layout_problems(&read("README.md"), &src, &tools, &docs, &root()));
}

#[test]
fn help_defaults_are_the_code() {
    assert_none("The help strings' defaults", default_problems(&cli(), &argument_sources()));
}

#[test]
fn fitting_notes_are_the_code() {
    assert_none("docs/fitting.md", fitting_problems(&read("docs/fitting.md"), &read("README.md")));
}

// The checks catch drift: each is run on a copy of a document (or of the CLI) with one defect.

fn edited(doc: &str, from: &str, to: &str) -> String {
    assert!(doc.contains(from), "the document no longer contains {from:?}");
    doc.replacen(from, to, 1)
}

#[test]
fn a_wrong_or_undocumented_flag_is_caught() {
    let cli = cli();
    let readme = read("README.md");
    let docs = user_docs();
    // A row showing a flag the command does not have, and a short flag it does not have.
    let bad = edited(&readme, "`aeroplant plot REC.csv --signals", "`aeroplant plot REC.csv --signal");
    let p = command_problems(&bad, &docs, &cli, &root());
    assert!(p.iter().any(|m| m.contains("`aeroplant plot` shows --signal,")), "{p:?}");
    let bad = edited(
        &readme,
        "`aeroplant plot REC.csv --signals q,theta,… -o",
        "`aeroplant plot REC.csv --signals q,theta,… -x",
    );
    let p = command_problems(&bad, &docs, &cli, &root());
    assert!(p.iter().any(|m| m.contains("shows -x")), "{p:?}");
    // A flag documented nowhere.
    let mut cli2 = cli.clone();
    let plot = cli2.iter_mut().find(|(c, _)| c == "plot").unwrap();
    plot.1.push(Flag { long: "--dpi".into(), short: None, help: "Resolution.".into() });
    let p = command_problems(&readme, &docs, &cli2, &root());
    assert!(p.iter().any(|m| m.contains("--dpi of `aeroplant plot`")), "{p:?}");
    // A command without a row.
    cli2.push(("mesh".into(), vec![]));
    let p = command_problems(&readme, &docs, &cli2, &root());
    assert!(p.iter().any(|m| m.contains("`aeroplant mesh` has no row")), "{p:?}");
}

#[test]
fn a_missing_layout_entry_is_caught() {
    let readme = read("README.md");
    let src = entries(&root().join("src"), false);
    let tools = entries(&root().join("tools"), true);
    let docs = entries(&root().join("docs"), false);
    let p = layout_problems(&edited(&readme, "`statespace.rs`", "`state_space.rs`"), &src, &tools, &docs, &root());
    assert!(p.iter().any(|m| m == "src/statespace.rs is not in README.md's Layout table"), "{p:?}");
    assert!(p.iter().any(|m| m.contains("names `state_space.rs`, which is nowhere")), "{p:?}");
    let p = layout_problems(&edited(&readme, "`fuzz/`", "`fuzzing`"), &src, &tools, &docs, &root());
    assert!(p.iter().any(|m| m == "tools/fuzz/ is not in README.md's Layout table"), "{p:?}");
    let p = layout_problems(&edited(&readme, "| `.ci/` |", "| `ci/` |"), &src, &tools, &docs, &root());
    assert!(p.iter().any(|m| m == ".ci/ is not in README.md's Layout table"), "{p:?}");
    let p =
        layout_problems(&edited(&readme, "`tutorial.md` (from", "the tutorial (from"), &src, &tools, &docs, &root());
    assert!(p.iter().any(|m| m == "docs/tutorial.md is not in README.md's Layout table"), "{p:?}");
}

#[test]
fn a_wrong_stated_default_is_caught() {
    let cli = cli();
    let sources = argument_sources();
    let with_help = |cmd: &str, flag: &str, f: &dyn Fn(&str) -> String| -> Vec<(String, Vec<Flag>)> {
        let mut c = cli.clone();
        let fl = c.iter_mut().find(|(n, _)| n == cmd).unwrap().1.iter_mut().find(|g| g.long == flag).unwrap();
        fl.help = f(&fl.help);
        c
    };
    // A clap default restated wrongly.
    let c = with_help("foxglove", "--port", &|h| h.replace("default 8765", "default 8766"));
    let p = default_problems(&c, &sources);
    assert!(p.iter().any(|m| m.contains("help says default '8766', clap's default is '8765'")), "{p:?}");
    // A hand-written default that is not the code's.
    let c = with_help("analyze", "--fit", &|h| h.replace("[default: roger]", "[default: minimum-state]"));
    let p = default_problems(&c, &sources);
    assert!(p.iter().any(|m| m.contains("help says default 'minimum-state', the code's is 'roger'")), "{p:?}");
    // The lag-count help as it was: the gate's range missing.
    let old = "Number of lag roots (Roger) or lag states (minimum-state). Default: Roger 2, 3 or 4, chosen by the \
               fit error; minimum-state 8.";
    let c = with_help("analyze", "--lags", &|_| old.to_string());
    let p = default_problems(&c, &sources);
    assert!(p.iter().any(|m| m.contains("--lags of `aeroplant analyze`: the code's lag counts")), "{p:?}");
    // A default phrase nobody checks.
    let c = with_help("plot", "--signals", &|h| format!("{h} Default: q"));
    let p = default_problems(&c, &sources);
    assert!(p.iter().any(|m| m.contains("this test does not check")), "{p:?}");
}

#[test]
fn a_wrong_fitting_note_is_caught() {
    let (fitting, readme) = (read("docs/fitting.md"), read("README.md"));
    let old = edited(&fitting, "(fixed roots, not optimised", "(fixed roots, not optimised unless asked");
    let p = fitting_problems(&old, &readme);
    assert!(p.iter().any(|m| m.contains("no flag optimises the roots of a given rule")), "{p:?}");
    let p =
        fitting_problems(&edited(&fitting, "`--lag-rule zaero|roger", "`--lag-rule zaero|optimised|roger"), &readme);
    assert!(p.iter().any(|m| m.contains("shows 'optimised', which the code refuses")), "{p:?}");
    let p = fitting_problems(&edited(&fitting, "Thresholds: root 1 %", "Thresholds: root 2 %"), &readme);
    assert!(p.iter().any(|m| m.contains("Thresholds: root 1 %, crossing 0.5 %, response 5 %.")), "{p:?}");
}
