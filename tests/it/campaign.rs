//! `aeroplant campaign` and `aeroplant campaign-merge` end to end, on the bundled male-uav case
//! (aeroelastic, two elastic modes, gust inputs and sensors), with runs of a second or two: a
//! run's recording is byte for byte the `aeroplant simulate` invocation `--list` says it stands
//! for; a closed-loop run's commands are the example law's on the recorded outputs; an
//! interrupted campaign resumes without redoing finished runs and ends with the uninterrupted
//! table; four shards merged give the unsharded table's bytes; a directory of another spec or
//! shard is refused; bad specs are one-line errors naming the file and the key.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn aeroplant(args: &[&str], max_runs: Option<usize>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_aeroplant"));
    c.args(args).env_remove(aeroplant::cli::campaign::MAX_RUNS_ENV);
    if let Some(n) = max_runs {
        c.env(aeroplant::cli::campaign::MAX_RUNS_ENV, n.to_string());
    }
    c.output().expect("run aeroplant")
}

fn ok(args: &[&str]) -> String {
    let o = aeroplant(args, None);
    assert!(o.status.success(), "aeroplant {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

/// The stderr of a failing command, without the plant's open-loop instability warning.
fn fails(args: &[&str]) -> String {
    let o = aeroplant(args, None);
    assert!(!o.status.success(), "aeroplant {args:?} succeeded");
    let e = String::from_utf8(o.stderr).unwrap();
    e.lines().filter(|l| !l.starts_with("aeroplant: warning:")).map(|l| format!("{l}\n")).collect()
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aeroplant-campaign-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The model artifact, assembled once per test process.
fn model() -> &'static Path {
    static M: OnceLock<PathBuf> = OnceLock::new();
    M.get_or_init(|| {
        let d = scratch("model");
        let m = d.join("m.json");
        let case = crate::harness::root().join("config/cases/male-uav");
        let args = ["assemble", case.to_str().unwrap(), "--scenario", "aeroelastic", "--elastic", "2"];
        ok(&[&args[..], &["-o", m.to_str().unwrap()]].concat());
        m
    })
}

/// A spec in `dir` for the shared model, with `body` after the model line.
fn spec(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("model = {:?}\n{body}", model().display().to_string())).unwrap();
    p
}

const MIXED: &str = r#"duration_s = 1.5
[[turbulence]]
model = "vonkarman"
level = "moderate"
alt = 300
seeds = [3, 11]
[[gust]]
H = [9, 107]
U = "cs25"
alt = 1000
t0 = 0.2
[[doublet]]
surface = "aileron_L"
amplitude = 0.02
start = 0.3
width = 0.2
[exceedance]
levels = { q = [0.01, 0.02] }
"#;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn campaign_run_recordings_are_bit_identical_to_simulate() {
    let d = scratch("identical");
    let sp = spec(&d, "mixed.toml", MIXED);
    let out = d.join("out");
    ok(&["campaign", s(&sp), "-o", s(&out), "--record", "--jobs", "2"]);
    let listed = ok(&["campaign", s(&sp), "--list"]);
    let lines: Vec<&str> = listed.lines().collect();
    assert_eq!(lines.len(), 5, "{listed}");
    for l in lines {
        let f: Vec<&str> = l.split('\t').collect();
        let args: Vec<&str> = f[3].strip_prefix("aeroplant ").unwrap().split(' ').collect();
        let rec = d.join(format!("{}-simulate.csv", f[0]));
        ok(&[&args[..], &["-o", s(&rec)]].concat());
        let a = std::fs::read(&rec).unwrap();
        let b = std::fs::read(out.join("runs").join(format!("{}.csv", f[0]))).unwrap();
        assert!(a == b, "run {} ({}) differs from `{}`", f[0], f[1], f[3]);
    }
    // The table: a header, one row per run in run order, the stated levels as columns.
    let table = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    let header: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(header[..4], ["run", "kind", "set", "controller"]);
    assert!(header.contains(&"q_exc_0.01") && header.contains(&"q_exc_0.02") && header.contains(&"w_exc_0.5pk"));
    assert!(header.contains(&"eta_1_peak") && header.contains(&"delta_aileron_L_rms"));
    let ids: Vec<&str> = rows[1..].iter().map(|r| r.split(',').next().unwrap()).collect();
    assert_eq!(ids, ["r0000", "r0001", "r0002", "r0003", "r0004"]);
    assert!(rows[1..].iter().all(|r| r.split(',').count() == header.len()));
    // The CS-25 gust of H = 107 m is stronger than that of H = 9 m (U_ds grows as H^(1/6)).
    let col =
        |r: &str, name: &str| r.split(',').nth(header.iter().position(|h| *h == name).unwrap()).unwrap().to_string();
    let u: Vec<f64> = [3, 4].iter().map(|&i| col(rows[i], "U_m_s").parse().unwrap()).collect();
    assert!(u[1] > u[0], "{u:?}");
    // Peak and RMS read back from the recording of r0003.
    let rec = aeroplant::cli::simulate::read_csv_recording(&out.join("runs/r0003.csv")).unwrap();
    let j = rec.names.iter().position(|n| n == "q").unwrap();
    let peak = rec.rows.iter().map(|r| r[j].abs()).fold(0.0, f64::max);
    assert_eq!(col(rows[4], "q_peak"), format!("{peak:?}"));
}

#[test]
fn closed_loop_commands_are_the_example_law_on_the_recorded_outputs() {
    let d = scratch("closed");
    let body = "duration_s = 1.0\ncontroller = \"example\"\n[[doublet]]\nsurface = \"elevator_L\"\namplitude = 0.01\nstart = 0.2\nwidth = 0.2\n";
    let body = body.replace("elevator_L", "ruddervator_L");
    let sp = spec(&d, "closed.toml", &body);
    let out = d.join("out");
    ok(&["campaign", s(&sp), "-o", s(&out), "--record"]);
    let opts = aeroplant::cli::simulate::SimOptions {
        config: None,
        rate_hz: None,
        allow_unstable: false,
        gusts: &[],
        turbulence: None,
        schedule: None,
    };
    let (_, _, plant) = aeroplant::cli::simulate::build_plant(model(), &opts).unwrap();
    let names: Vec<String> = plant.outputs_signals().iter().map(|s| s.name.clone()).collect();
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let surfaces: Vec<aeroplant_law::SurfaceSpec> = plant
        .surfaces()
        .iter()
        .zip(plant.actuators())
        .map(|(s, a)| aeroplant_law::SurfaceSpec {
            name: s.clone(),
            min_rad: a.limits.min,
            max_rad: a.limits.max,
            trim_rad: a.trim,
        })
        .collect();
    let mut law = aeroplant_law::ControlLaw::new(aeroplant_law::Gains::bundled(), &refs, &surfaces).unwrap();
    let rec = aeroplant::cli::simulate::read_csv_recording(&out.join("runs/r0000.csv")).unwrap();
    let ns = plant.surfaces().len();
    let y0 = 2 + ns; // step_index, sim_time_s, cmd:<surface>..., outputs...
    assert_eq!(rec.names[y0..], names[..]);
    let doublet = aeroplant::runtime::simulate::Doublet {
        surface: "ruddervator_L".into(),
        amplitude_rad: 0.01,
        start_s: 0.2,
        width_s: 0.2,
    };
    let di = plant.surfaces().iter().position(|s| s == "ruddervator_L").unwrap();
    let mut cmd = vec![0.0; ns];
    let mut moved = false;
    for w in rec.rows.windows(2) {
        // Row i holds the command over [t_{i-1}, t_i): the law on row i-1's outputs.
        law.step(&w[0][y0..], &aeroplant_law::References::default(), plant.dt_s(), &mut cmd);
        let k = w[1][0] as u64 - 1;
        cmd[di] += doublet.value_at(k as f64 * plant.dt_s());
        let recorded = &w[1][2..2 + ns];
        assert!(cmd.iter().zip(recorded).all(|(a, b)| a.to_bits() == b.to_bits()), "step {k}: {cmd:?} vs {recorded:?}");
        moved |= cmd.iter().zip(plant.trim_command()).enumerate().any(|(i, (a, t))| i != di && a != t);
    }
    assert!(moved, "the law never moved a surface the doublet does not drive");
}

const SIX: &str = r#"duration_s = 1.0
[[turbulence]]
model = "dryden"
sigma = 1.5
L = 300
seeds = { from = 1, count = 4 }
[[gust]]
axis = "vertical"
H = { from = 9, to = 107, count = 2 }
U = 6
"#;

fn row_files(dir: &Path) -> Vec<(String, std::time::SystemTime, String)> {
    let mut v: Vec<_> = std::fs::read_dir(dir.join("rows"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            let m = std::fs::metadata(&p).unwrap().modified().unwrap();
            (p.file_name().unwrap().to_string_lossy().into_owned(), m, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

#[test]
fn an_interrupted_campaign_resumes_without_redoing_finished_runs() {
    let d = scratch("resume");
    let sp = spec(&d, "six.toml", SIX);
    let (whole, part) = (d.join("whole"), d.join("part"));
    ok(&["campaign", s(&sp), "-o", s(&whole)]);
    let o = aeroplant(&["campaign", s(&sp), "-o", s(&part), "--jobs", "2"], Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("stopped after 3 of 6 runs"), "{err}");
    assert!(!part.join("results.csv").exists(), "an interrupted campaign wrote a table");
    let first = row_files(&part);
    assert_eq!(first.iter().map(|r| r.0.as_str()).collect::<Vec<_>>(), ["r0000.csv", "r0001.csv", "r0002.csv"]);
    let msg = ok(&["campaign", s(&sp), "-o", s(&part), "--jobs", "2"]);
    assert!(msg.contains("3 run now on 2 jobs, 3 already done"), "{msg}");
    let after = row_files(&part);
    assert_eq!(after.len(), 6);
    assert_eq!(after[..3], first[..], "a finished run was computed again");
    assert_eq!(std::fs::read(part.join("results.csv")).unwrap(), std::fs::read(whole.join("results.csv")).unwrap());
    // Run again: nothing to do, the same table.
    let msg = ok(&["campaign", s(&sp), "-o", s(&part)]);
    assert!(msg.contains("0 run now") && msg.contains("6 already done"), "{msg}");
    assert_eq!(std::fs::read(part.join("results.csv")).unwrap(), std::fs::read(whole.join("results.csv")).unwrap());
}

#[test]
fn four_shards_merged_are_the_unsharded_table() {
    let d = scratch("shards");
    let sp = spec(&d, "six.toml", SIX);
    let whole = d.join("whole");
    ok(&["campaign", s(&sp), "-o", s(&whole), "--jobs", "1"]);
    let shards: Vec<PathBuf> = (1..=4).map(|i| d.join(format!("shard{i}"))).collect();
    for (i, dir) in shards.iter().enumerate() {
        ok(&["campaign", s(&sp), "-o", s(dir), "--shard", &format!("{}/4", i + 1)]);
    }
    // Shard 1 of 4 has runs 0 and 4.
    let t1 = std::fs::read_to_string(shards[0].join("results.csv")).unwrap();
    assert_eq!(t1.lines().skip(1).map(|l| &l[..5]).collect::<Vec<_>>(), ["r0000", "r0004"]);
    let merged = d.join("merged");
    let mut args = vec!["campaign-merge"];
    args.extend(shards.iter().map(|p| s(p)));
    args.extend(["-o", s(&merged)]);
    ok(&args);
    assert_eq!(std::fs::read(merged.join("results.csv")).unwrap(), std::fs::read(whole.join("results.csv")).unwrap());
    // A missing shard and a shard given twice are refused, naming the runs.
    let e = fails(&["campaign-merge", s(&shards[0]), s(&shards[1]), s(&shards[3]), "-o", s(&d.join("m2"))]);
    assert!(e.contains("1 of 6 runs missing: r0002") && e.lines().count() == 1, "{e}");
    let e = fails(&[
        "campaign-merge",
        s(&shards[0]),
        s(&shards[0]),
        s(&shards[1]),
        s(&shards[2]),
        s(&shards[3]),
        "-o",
        s(&d.join("m3")),
    ]);
    assert!(e.contains("runs more than once: r0000 (in") && e.contains("r0004 (in"), "{e}");
    // Shards of another spec are refused.
    let other = spec(&d, "other.toml", &SIX.replace("duration_s = 1.0", "duration_s = 0.5"));
    let o4 = d.join("other4");
    ok(&["campaign", s(&other), "-o", s(&o4), "--shard", "4/4"]);
    let e = fails(&["campaign-merge", s(&shards[0]), s(&shards[1]), s(&shards[2]), s(&o4), "-o", s(&d.join("m4"))]);
    assert!(e.contains("is a campaign of another spec"), "{e}");
}

#[test]
fn a_directory_of_another_spec_or_shard_is_refused() {
    let d = scratch("refuse");
    let sp = spec(&d, "six.toml", SIX);
    let dir = d.join("out");
    ok(&["campaign", s(&sp), "-o", s(&dir), "--shard", "1/4"]);
    // A comment does not change the campaign: the same directory resumes it.
    let same = spec(&d, "same.toml", &format!("# the same runs\n{SIX}"));
    ok(&["campaign", s(&same), "-o", s(&dir), "--shard", "1/4"]);
    let e = fails(&["campaign", s(&sp), "-o", s(&dir), "--shard", "2/4"]);
    assert!(e.contains("holds shard 1/4, this run is shard 2/4"), "{e}");
    let other = spec(&d, "other.toml", &SIX.replace("sigma = 1.5", "sigma = 2.5"));
    let e = fails(&["campaign", s(&other), "-o", s(&dir), "--shard", "1/4"]);
    assert!(e.contains("holds a campaign of another spec") && e.lines().count() == 1, "{e}");
}

#[test]
fn runs_at_flight_conditions_are_simulate_on_the_model_assemble_at_writes() {
    // Every run at each condition, condition by condition; each recording is byte-identical to
    // `simulate` on the model `assemble --at` writes there (the same case and options as the
    // campaign's model), open and closed loop.
    let d = scratch("conditions");
    let at = ["V=55", "V=62,altitude=800"];
    let body = format!(
        "conditions = [{:?}, {:?}]\nduration_s = 1.5\n[[doublet]]\nsurface = \"aileron_L\"\namplitude = 0.02\nstart = 0.2\nwidth = 0.3\n\
         [[turbulence]]\nmodel = \"dryden\"\nlevel = \"moderate\"\nalt = 300\nseeds = [4]\ncontroller = [\"none\", \"example\"]\n",
        at[0], at[1]
    );
    let sp = spec(&d, "at.toml", &body);
    let out = d.join("out");
    ok(&["campaign", s(&sp), "-o", s(&out), "--record", "--jobs", "2"]);
    let table = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows: Vec<&str> = table.lines().collect();
    assert_eq!(rows.len(), 1 + 2 * 3, "{table}");
    assert!(rows[0].split(',').any(|h| h == "condition"));
    assert!(rows[1].contains(",V=55,") && rows[4].contains("\"V=62,altitude=800\""), "{table}");
    let listed = ok(&["campaign", s(&sp), "--list"]);
    let case = crate::harness::root().join("config/cases/male-uav");
    for (ci, c) in at.iter().enumerate() {
        let m = d.join(format!("m{ci}.json"));
        ok(&["assemble", s(&case), "--scenario", "aeroelastic", "--elastic", "2", "--at", c, "-o", s(&m)]);
        for l in listed.lines().skip(3 * ci).take(3) {
            let f: Vec<&str> = l.split('\t').collect();
            let Some(cmd) = f[3].strip_prefix("aeroplant simulate ") else {
                // the closed-loop run: checked against --batch 1 below and the law elsewhere
                assert_eq!(f[3], format!("closed loop (example) at {c}: no simulate equivalent"));
                continue;
            };
            let placeholder = format!("<the model of `aeroplant assemble CASE --at {c}`>");
            let args: Vec<&str> = cmd.strip_prefix(&placeholder).unwrap().split_whitespace().collect();
            let rec = d.join(format!("{}-simulate.csv", f[0]));
            ok(&[&["simulate", s(&m)][..], &args[..], &["-o", s(&rec)]].concat());
            let a = std::fs::read(&rec).unwrap();
            let b = std::fs::read(out.join("runs").join(format!("{}.csv", f[0]))).unwrap();
            assert!(a == b, "run {} at {c} differs from `simulate` on the model of `assemble --at {c}`", f[0]);
        }
    }
    // The closed-loop runs: the example law bound to each condition's own trim, so the two
    // conditions' closed-loop rows differ from each other and the table matches --batch 1.
    let one = d.join("one");
    ok(&["campaign", s(&sp), "-o", s(&one), "--jobs", "1", "--batch", "1"]);
    assert_eq!(std::fs::read(one.join("results.csv")).unwrap(), table.as_bytes());
}

#[test]
fn bad_campaign_specs_are_one_line_errors_naming_file_and_key() {
    let d = scratch("bad");
    let cases = [
        ("duration_s = 1\n[[gust]]\nH = 9\nU = 5\nseed = 3\n", "line 6: unknown field `seed`"),
        (
            "duration_s = 1\n[[doublet]]\nsurface = \"flap\"\namplitude = 0.1\nstart = 0\nwidth = 1\n",
            "doublet[0]: surface 'flap' is not a plant input",
        ),
        (
            "duration_s = 1\n[[gust]]\nH = 9\nU = 5\n[exceedance]\nlevels = { nz = [1.0] }\n",
            "exceedance.levels.nz: the plant has no output 'nz'",
        ),
        (
            "duration_s = 1\n[[turbulence]]\nmodel = \"dryden\"\nlevel = \"stormy\"\nalt = 300\nseeds = 1\n",
            "turbulence[0]: ",
        ),
        ("duration_s = -1\n[[gust]]\nH = 9\nU = 5\n", "gust[0].duration_s: must be > 0"),
        ("duration_s = 1\n[[gust]]\nH = { from = 9, to = 107 }\nU = 5\n", "gust[0].H: a range needs 'count'"),
        ("conditions = [\"V=55\", \"V=-3\"]\nduration_s = 1\n[[gust]]\nH = 9\nU = 5\n", "conditions[1]: 'V=-3'"),
    ];
    for (i, (body, want)) in cases.iter().enumerate() {
        let sp = spec(&d, &format!("bad{i}.toml"), body);
        let e = fails(&["campaign", s(&sp), "-o", s(&d.join(format!("o{i}")))]);
        let e: Vec<&str> = e.lines().collect();
        assert!(e.len() == 1 && e[0].contains(s(&sp)) && e[0].contains(want), "case {i}: {e:?}, want {want}");
    }
}

#[test]
fn the_example_campaign_spec_is_the_thousand_run_turbulence_campaign() {
    let p = crate::harness::root().join("config/campaigns/male-uav-turbulence.toml");
    let spec = aeroplant::campaign::spec::load(&p).unwrap();
    let runs = aeroplant::campaign::runs::expand(&spec).unwrap();
    assert_eq!(runs.len(), 1000);
    assert_eq!((runs[0].id.as_str(), runs[999].id.as_str()), ("r0000", "r0999"));
    assert!(runs.iter().all(|r| r.kind == "turbulence" && r.duration_s == 60.0));
    assert_eq!(runs[7].turbulence.as_deref(), Some("dryden:level=moderate,alt=300.0,seed=8"));
}

/// Every file under `dir` (relative path, bytes), sorted.
/// The index of the results table's column `name` (from its header line).
fn column(table: &str, name: &str) -> usize {
    table.lines().next().unwrap().split(',').position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"))
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["rows", "runs"] {
        let Ok(rd) = std::fs::read_dir(dir.join(sub)) else { continue };
        for e in rd {
            let p = e.unwrap().path();
            out.push((p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap()));
        }
    }
    out.sort();
    out
}

/// Runs of every kind, three lengths and both controllers in one block (and refilled slots):
/// the lockstep campaign writes the bytes of the one-run-at-a-time campaign, recordings and table.
#[test]
fn lockstep_blocks_of_mixed_runs_are_bit_identical_to_single_runs() {
    let d = scratch("lockstep");
    std::fs::write(d.join("in.csv"), "t,aileron_L\n0,0\n0.2,0.01\n0.4,-0.01\n").unwrap();
    let body = r#"duration_s = 0.8
[[turbulence]]
model = "dryden"
sigma = 1.5
L = 300
seeds = [5, 6]
duration_s = 1.1
controller = ["none", "example"]
[[gust]]
H = [20, 80]
U = 6
duration_s = 0.5
[[doublet]]
surface = "ruddervator_L"
amplitude = 0.01
start = 0.1
width = 0.2
controller = ["example", "none"]
[[input]]
file = "in.csv"
duration_s = 0.7
"#;
    let sp = spec(&d, "mixed.toml", body);
    let single = d.join("single");
    ok(&["campaign", s(&sp), "-o", s(&single), "--record", "--jobs", "1", "--batch", "1"]);
    let want = files(&single);
    assert_eq!(want.len(), 2 * 9, "nine runs, a row and a recording each");
    let table = std::fs::read_to_string(single.join("results.csv")).unwrap();
    let steps: std::collections::BTreeSet<&str> =
        table.lines().skip(1).map(|l| l.split(',').nth(column(&table, "steps")).unwrap()).collect();
    assert!(steps.len() >= 3, "runs of three lengths: {steps:?}");
    for (tag, jobs, batch) in [("one", "1", "16"), ("refill", "2", "3")] {
        let out = d.join(tag);
        ok(&["campaign", s(&sp), "-o", s(&out), "--record", "--jobs", jobs, "--batch", batch]);
        let got = files(&out);
        assert_eq!(got.len(), want.len(), "--batch {batch}");
        for ((pa, a), (pb, b)) in want.iter().zip(&got) {
            assert_eq!(pa, pb);
            assert!(a == b, "--batch {batch} --jobs {jobs}: {} differs from the single run's", pa.display());
        }
        assert_eq!(std::fs::read_to_string(out.join("results.csv")).unwrap(), table);
    }
}

/// Runs that diverge at different steps leave a block one by one, as they stop alone; a run
/// whose command is refused mid-block fails the campaign with the error of the single run, and
/// the runs that finished are the single runs' bytes.
#[test]
fn diverging_and_refused_runs_in_a_block_end_as_they_do_alone() {
    let d = scratch("lockstep-ends");
    std::fs::write(d.join("p.toml"), "rate_hz = 1000\n[divergence]\nmax_state_norm = 2\n").unwrap();
    let sp = spec(&d, "diverge.toml", "config = \"p.toml\"\nduration_s = 1.0\n[[gust]]\nH = 50\nU = [1, 5, 15, 30]\n");
    let (a, b) = (d.join("a"), d.join("b"));
    ok(&["campaign", s(&sp), "-o", s(&a), "--record", "--jobs", "1", "--batch", "1"]);
    ok(&["campaign", s(&sp), "-o", s(&b), "--record", "--jobs", "1", "--batch", "8"]);
    assert!(files(&a) == files(&b), "the diverging runs differ between --batch 1 and --batch 8");
    let table = std::fs::read_to_string(a.join("results.csv")).unwrap();
    let diverged: Vec<&str> =
        table.lines().skip(1).map(|l| l.split(',').nth(column(&table, "diverged_at")).unwrap()).collect();
    assert!(diverged[0].is_empty() && diverged[1..].iter().all(|k| !k.is_empty()), "{diverged:?}");
    assert!(diverged[1] != diverged[2] && diverged[2] != diverged[3], "{diverged:?}");

    // 0.5 rad is beyond the ±0.349 rad limits: refused at the doublet's start (step 300).
    let body = "duration_s = 1.0\n[[gust]]\nH = 50\nU = 3\nduration_s = 0.6\n[[doublet]]\nsurface = \"aileron_L\"\namplitude = [0.01, 0.5, 0.02]\nstart = 0.3\nwidth = 0.2\n";
    let sp = spec(&d, "refused.toml", body);
    let (a, b) = (d.join("ra"), d.join("rb"));
    let ea = fails(&["campaign", s(&sp), "-o", s(&a), "--jobs", "1", "--batch", "1"]);
    let eb = fails(&["campaign", s(&sp), "-o", s(&b), "--jobs", "1", "--batch", "8"]);
    let last = |e: &str| e.lines().last().unwrap_or_default().to_string();
    assert_eq!(last(&ea), "error: run r0002: command for step 300: deflection outside the position limits");
    assert_eq!(last(&eb), last(&ea));
    // one at a time, the runs before the refused one finished; in a block, the runs started with it
    let (fa, fb) = (files(&a), files(&b));
    assert_eq!(
        fa.iter().map(|f| f.0.clone()).collect::<Vec<_>>(),
        [PathBuf::from("rows/r0000.csv"), "rows/r0001.csv".into()]
    );
    assert_eq!(fb.len(), 3, "{:?}", fb.iter().map(|f| &f.0).collect::<Vec<_>>());
    assert!(fa.iter().all(|f| fb.contains(f)));
}
