//! `aeroplant dlm` and the aeroplant-dlm crate on the male-uav panel model
//! (config/cases/male-uav/dlm): the generalized tables against the shipped aero.op4 / gust.op4,
//! and the one-line errors of bad input.
//!
//! The shipped tables were made with panelaero's parabolic DLM and Laschka's kernel integrals,
//! the classic DLM that is also our default: our independent implementation must reproduce them
//! to round-off (through the CLI: AIC, generalisation, gust phase, OP4 writer). The quartic
//! refinement (Desmarais: Rodden, Taylor & McIntosh 1998) differs from it by the measured method
//! difference below (docs/dlm.md), which is bounded here so that a change shows.

use std::path::{Path, PathBuf};
use std::process::Command;

use aeroplant::io::op4::Op4File;
use aeroplant_dlm::{Aic, AicOptions, Generalizer, PanelFile};
use nalgebra::{Complex, DMatrix};

fn case_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/cases/male-uav")
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aeroplant-it-dlm-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_aeroplant")).arg("dlm").args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// max |a − b| / max |b|.
fn rel(a: &DMatrix<Complex<f64>>, b: &DMatrix<Complex<f64>>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    let d = a.iter().zip(b.iter()).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
    d / b.iter().map(|y| y.norm()).fold(0.0, f64::max)
}

const KS: [f64; 14] = [0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0];

#[test]
fn generalize_by_default_reproduces_aero_and_gust_op4() {
    let out = scratch("gen");
    let o = out.to_str().unwrap();
    let c = case_dir();
    let (code, stdout, stderr) = run(&[c.to_str().unwrap(), "--generalize", "-o", o]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("wrote ") && stdout.contains("aero.op4") && stdout.contains("gust.op4"), "{stdout}");
    let mine = Op4File::read(&out.join("aero.op4")).unwrap();
    let mine_g = Op4File::read(&out.join("gust.op4")).unwrap();
    let shipped = Op4File::read(&c.join("aero.op4")).unwrap();
    let shipped_g = Op4File::read(&c.join("gust.op4")).unwrap();
    for (i, k) in KS.iter().enumerate() {
        for (a, b, name) in [
            (&mine, &shipped, format!("QHH{:02}", i + 1)),
            (&mine, &shipped, format!("QHC{:02}", i + 1)),
            (&mine_g, &shipped_g, format!("QHG{:02}", i + 1)),
        ] {
            let e = rel(&a.get(&name).unwrap().to_complex(), &b.get(&name).unwrap().to_complex());
            assert!(e < 1e-9, "{name} (k = {k}): max rel error {e:.3e}");
        }
    }
    // the regenerated case loads and its tables are the case's
    let _ = std::fs::remove_dir_all(&out);
}

/// The quartic refinement (quartic, Desmarais) against the shipped (parabolic, Laschka) tables at
/// four k: the measured differences (docs/dlm.md) with a small margin.
#[test]
fn quartic_refinement_against_the_shipped_tables() {
    let c = case_dir();
    let label = c.join("dlm/panels.json");
    let pf = PanelFile::read(&label).unwrap();
    let set = pf.panel_set("panels.json").unwrap();
    let nw = Op4File::read(&c.join("dlm/normalwash.op4")).unwrap();
    let real = |n: &str| nw.get(n).unwrap().to_real().unwrap();
    let b = pf.b_ref_semichord.unwrap();
    let gen = Generalizer::new(&set, real("D1"), real("D2"), real("GL"), b, 3.6158188034188035).unwrap();
    let quartic = AicOptions {
        spanwise: aeroplant_dlm::SpanwiseFit::Quartic,
        approx: aeroplant_dlm::IntegralApprox::Desmarais,
        threads: 0,
    };
    let aic = Aic::new(&set, 0.15, b, quartic).unwrap();
    let shipped = Op4File::read(&c.join("aero.op4")).unwrap();
    let shipped_g = Op4File::read(&c.join("gust.op4")).unwrap();
    // (k index, bound on Q_hh and Q_hc, bound on Q_hG); measured 0.47/0.59/0.57 %, 0.85/1.06/1.38 %,
    // 1.68/1.91/3.30 %, 4.56/4.83/9.39 %
    for (i, bound, bound_g) in [(5usize, 0.007, 0.007), (9, 0.012, 0.015), (11, 0.021, 0.036), (13, 0.052, 0.10)] {
        let k = KS[i];
        let f = gen.from_products(k, &aic.qjj_times(k, &gen.all_normalwash(k)).unwrap());
        let n = i + 1;
        let ehh = rel(&f.qhh, &shipped.get(&format!("QHH{n:02}")).unwrap().to_complex());
        let ehc = rel(&f.qhc, &shipped.get(&format!("QHC{n:02}")).unwrap().to_complex());
        let ehg = rel(&f.qhg, &shipped_g.get(&format!("QHG{n:02}")).unwrap().to_complex());
        eprintln!("k = {k}: QHH {ehh:.3e}  QHC {ehc:.3e}  QHG {ehg:.3e}");
        assert!(ehh < bound && ehc < bound, "k = {k}: QHH {ehh:.3e}, QHC {ehc:.3e} (bound {bound})");
        assert!(ehg < bound_g, "k = {k}: QHG {ehg:.3e} (bound {bound_g})");
        // and not identical: the methods do differ
        assert!(ehh > 1e-4, "k = {k}: QHH {ehh:.3e}");
    }
}

fn panels_json_with(edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let text = std::fs::read_to_string(case_dir().join("dlm/panels.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    serde_json::to_string(&v).unwrap()
}

#[test]
fn bad_input_is_one_line_and_writes_nothing() {
    let dir = scratch("bad");
    let small = |v: &mut serde_json::Value| {
        // keep 16 wing panels (2 strips) to make the runs short
        let p = v["panels"].as_array().unwrap()[..16].to_vec();
        let s = v["surface"].as_array().unwrap()[..16].to_vec();
        v["panels"] = serde_json::Value::Array(p);
        v["surface"] = serde_json::Value::Array(s);
    };
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let good = write("good.json", panels_json_with(small));
    let degenerate = write(
        "degenerate.json",
        panels_json_with(|v| {
            small(v);
            let p = v["panels"][3].clone();
            v["panels"][3][1] = p[0].clone();
            v["panels"][3][2] = p[3].clone();
        }),
    );
    let mirrored = write(
        "mirrored.json",
        panels_json_with(|v| {
            small(v);
            let p = v["panels"][5].clone();
            v["panels"][5] = serde_json::json!([p[3], p[2], p[1], p[0]]);
        }),
    );
    let out = dir.join("aic.npz");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec![degenerate.display().to_string(), "-o".into(), o.into()], "panel 3: degenerate: zero chord"),
        (vec![mirrored.display().to_string(), "-o".into(), o.into()], "panel 5: inverted: the normal points down"),
        (
            vec![good.display().to_string(), "--mach".into(), "1.2".into(), "-o".into(), o.into()],
            "--mach: Mach 1.2: must be < 1",
        ),
        (
            vec![good.display().to_string(), "--mach=-0.1".into(), "-o".into(), o.into()],
            "--mach: Mach -0.1: must be >= 0",
        ),
        (vec![good.display().to_string(), "--k".into(), "0.1,-0.5".into(), "-o".into(), o.into()], "--k: k[1] = -0.5"),
        (vec![good.display().to_string(), "--k".into(), "0.1,NaN".into(), "-o".into(), o.into()], "--k: k[1] = NaN"),
        (
            vec![good.display().to_string(), "--k".into(), "0.1,x".into(), "-o".into(), o.into()],
            "--k: 'x' is not a number",
        ),
        (
            vec![good.display().to_string(), "-o".into(), dir.join("aic.txt").display().to_string()],
            "unknown extension (expected .npz or .op4)",
        ),
        (vec![dir.join("missing.json").display().to_string(), "-o".into(), o.into()], "missing.json: cannot read"),
    ];
    for (args, want) in &cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, stdout, stderr) = run(&a);
        assert_eq!(code, 2, "{args:?}: {stdout} {stderr}");
        let line = stderr.trim_end();
        assert_eq!(line.lines().count(), 1, "{args:?}: not one line: {stderr}");
        assert!(line.contains(want), "{args:?}: {line:?} lacks {want:?}");
        eprintln!("{line}");
    }
    assert!(!out.exists(), "an error wrote {}", out.display());
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains(".tmp-")));

    // a good run writes the npz: k, mach, Qjj (2 x 16 x 16 complex128)
    let (code, _, stderr) = run(&[good.to_str().unwrap(), "--k", "0,0.5", "-o", o]);
    assert_eq!(code, 0, "{stderr}");
    let bytes = std::fs::read(&out).unwrap();
    let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    let mut names: Vec<String> = z.file_names().map(str::to_string).collect();
    names.sort();
    assert_eq!(names, ["Qjj.npy", "k.npy", "mach.npy"]);
    let mut q = Vec::new();
    std::io::Read::read_to_end(&mut z.by_name("Qjj.npy").unwrap(), &mut q).unwrap();
    let head = String::from_utf8_lossy(&q[..128]).into_owned();
    assert!(head.contains("'descr': '<c16'") && head.contains("'shape': (2, 16, 16)"), "{head}");
    assert_eq!(q.len(), 128 + 2 * 16 * 16 * 16);

    // --generalize: a case whose normalwash.op4 lacks GL names the file and the matrix
    let case = dir.join("case");
    std::fs::create_dir_all(case.join("dlm")).unwrap();
    for f in ["manifest.toml", "aero.op4", "gust.op4", "structure.op4", "sensors.op4", "derivatives.toml"] {
        std::fs::copy(case_dir().join(f), case.join(f)).unwrap();
    }
    std::fs::copy(case_dir().join("dlm/panels.json"), case.join("dlm/panels.json")).unwrap();
    let nw = std::fs::read_to_string(case_dir().join("dlm/normalwash.op4")).unwrap();
    let cut = nw.find("GL      ").map(|p| nw[..p].rfind('\n').unwrap() + 1).unwrap();
    std::fs::write(case.join("dlm/normalwash.op4"), &nw[..cut]).unwrap();
    let gen_out = dir.join("gen");
    let (code, _, stderr) =
        run(&[case.to_str().unwrap(), "--generalize", "-o", gen_out.to_str().unwrap(), "--mach", "0.15"]);
    assert_eq!(code, 2, "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("normalwash.op4") && stderr.contains("GL"), "{stderr}");
    eprintln!("{}", stderr.trim_end());
    assert!(!gen_out.join("aero.op4").exists());
    let (code, _, stderr) = run(&[case.to_str().unwrap(), "--generalize", "--mach", "1.0"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("--mach: Mach 1: must be < 1"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
