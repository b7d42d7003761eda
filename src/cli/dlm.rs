//! `aeroplant dlm`: the doublet-lattice method of the `aeroplant-dlm` crate (tools/dlm) from the
//! command line.
//!
//! - `aeroplant dlm PANELS.json [--mach M] [--k LIST] -o AIC.npz|AIC.op4`: the panel AIC
//!   `Q_jj(k)` (Δc_p per w/V, panelaero's sign) at each k (ours, k = ω b/V with the file's
//!   `b_ref_semichord`). The `.npz` holds `k` (n_k), `mach` (scalar) and `Qjj`
//!   (n_k × n × n, complex128); the `.op4` holds `QJJ01`, `QJJ02`, … (complex, form 1). `--mach`
//!   and `--k` default to the file's `mach` and `k`.
//! - `aeroplant dlm CASE_DIR --generalize [--mach M,...] [-o OUTDIR]`: reads
//!   `CASE_DIR/dlm/panels.json` and `CASE_DIR/dlm/normalwash.op4` (`D1`, `D2`, `GL`), computes
//!   `Q = GLᵀ Q_jj W` at every tabulated k of each Mach set of the manifest (or of the sets
//!   selected by `--mach`) and writes the tables the case format reads: the `[aero]` file
//!   (`aero.op4`: the `qhh_names`/`qhc_names` matrices of every set, interleaved per k as
//!   NASTRAN/pyNastran write them) and the `[aero.gust]` file (`gust.op4`: `qhg_names`, columns
//!   in the manifest's order) under their manifest file names in OUTDIR (default
//!   `CASE_DIR/dlm/generated`, printed). A `--mach` that is not a Mach set of the manifest is
//!   written under new names (`QHHa01`, `QHCa01`, `QHGa01` for the first such Mach, `b` for the
//!   second, …) and the `[aero.<label>]` table to add to the manifest is written to
//!   `OUTDIR/aero_sets.toml` and printed. The sign follows the manifest's `[aero] sign`.
//!   The gust front passes the c.g. at t = 0: its x in the panel (aero) frame is the manifest's
//!   `[mass] cg_from_nose_x_aft` (the aero frame's origin is the nose), or `--x-cg`.
//!
//! `--spanwise quartic|parabolic` and `--integrals desmarais|laschka` choose the method
//! (default: `parabolic` with `laschka`, the classic DLM of NASTRAN and panelaero's default,
//! which reproduces tables made with them to round-off; `quartic` with `desmarais` is Rodden,
//! Taylor & McIntosh's 1998 refinement, see `docs/dlm.md` for the choice).
//!
//! Bad input is one line naming the file, panel, matrix or value, and nothing is written: every
//! output goes to a temporary file in the output directory, renamed only when all succeeded.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use aeroplant_dlm::{Aic, AicOptions, Generalizer, IntegralApprox, PanelFile, SpanwiseFit};
use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use nalgebra::{Complex, DMatrix};

use crate::io::op4::{self, Op4Data, Op4File};

#[derive(Debug, Clone, Args)]
pub struct DlmArgs {
    /// PANELS.json (AIC), or a case directory with --generalize.
    pub input: PathBuf,
    /// Generalize: CASE_DIR/dlm/{panels.json,normalwash.op4} -> the case's QHH, QHC, QHG tables.
    #[arg(long)]
    pub generalize: bool,
    /// Mach number (AIC; default: the panel file's), or with --generalize a comma list of Mach
    /// sets (default: every Mach set of the manifest).
    #[arg(long)]
    pub mach: Option<String>,
    /// Reduced frequencies k = omega b / V, comma-separated (AIC only; default: the panel file's).
    #[arg(long)]
    pub k: Option<String>,
    /// Output: AIC.npz or AIC.op4 (AIC); OUTDIR (with --generalize, default CASE_DIR/dlm/generated).
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Spanwise approximation of the incremental kernel: quartic (Rodden et al. 1998) | parabolic.
    #[arg(long, default_value = "parabolic")]
    pub spanwise: String,
    /// Kernel integrals I1, I2: desmarais (1982) | laschka (1963).
    #[arg(long, default_value = "laschka")]
    pub integrals: String,
    /// x of the c.g. in the panel frame (m, downstream from the nose): where the gust front is at
    /// t = 0. Default: the manifest's [mass] cg_from_nose_x_aft.
    #[arg(long)]
    pub x_cg: Option<f64>,
    /// Threads, 0 = all cores.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

fn options(args: &DlmArgs) -> Result<AicOptions> {
    let spanwise = match args.spanwise.as_str() {
        "quartic" => SpanwiseFit::Quartic,
        "parabolic" => SpanwiseFit::Parabolic,
        o => bail!("--spanwise: unknown '{o}' (expected quartic or parabolic)"),
    };
    let approx = match args.integrals.as_str() {
        "desmarais" => IntegralApprox::Desmarais,
        "laschka" => IntegralApprox::Laschka,
        o => bail!("--integrals: unknown '{o}' (expected desmarais or laschka)"),
    };
    Ok(AicOptions { spanwise, approx, threads: args.threads })
}

fn parse_list(flag: &str, s: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            let t = t.trim();
            t.parse::<f64>().map_err(|_| anyhow!("{flag}: '{t}' is not a number"))
        })
        .collect::<Result<_>>()?;
    if v.is_empty() {
        bail!("{flag}: empty list");
    }
    Ok(v)
}

/// `aeroplant dlm ...`: the report printed on success.
pub fn run(args: &DlmArgs) -> Result<String> {
    let opts = options(args)?;
    if args.generalize {
        if args.k.is_some() {
            bail!("--k: not used with --generalize (the case's k lists are used)");
        }
        generalize(args, opts)
    } else {
        aic(args, opts)
    }
}

/// Write `bytes` to `path` through a temporary file in the same directory (renamed by
/// [`Staged::commit`]).
struct Staged {
    files: Vec<(PathBuf, PathBuf)>,
}

impl Staged {
    fn new() -> Staged {
        Staged { files: Vec::new() }
    }
    fn stage(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        let name = path.file_name().ok_or_else(|| anyhow!("{}: not a file name", path.display()))?;
        let tmp = path.with_file_name(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
        std::fs::write(&tmp, bytes).with_context(|| format!("{}: cannot write", tmp.display()))?;
        self.files.push((tmp, path.to_path_buf()));
        Ok(())
    }
    fn commit(mut self) -> Result<()> {
        for (tmp, path) in std::mem::take(&mut self.files) {
            std::fs::rename(&tmp, &path).with_context(|| format!("{}: cannot write", path.display()))?;
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

fn read_panels(path: &Path) -> Result<(PanelFile, aeroplant_dlm::PanelSet)> {
    let label = path.display().to_string();
    let pf = PanelFile::read(path)?;
    let set = pf.panel_set(&label)?;
    Ok((pf, set))
}

fn aic(args: &DlmArgs, opts: AicOptions) -> Result<String> {
    let out = args.output.as_ref().ok_or_else(|| anyhow!("-o: missing output file (AIC.npz or AIC.op4)"))?;
    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "npz" && ext != "op4" {
        bail!("-o {}: unknown extension (expected .npz or .op4)", out.display());
    }
    let label = args.input.display().to_string();
    let (pf, set) = read_panels(&args.input)?;
    let mach = match &args.mach {
        Some(s) => {
            let v = parse_list("--mach", s)?;
            if v.len() != 1 {
                bail!("--mach: one Mach number for the AIC (got {})", v.len());
            }
            v[0]
        }
        None => pf.mach.ok_or_else(|| anyhow!("{label}: no 'mach' in the panel file; give --mach"))?,
    };
    aeroplant_dlm::check_mach(mach).map_err(|e| anyhow!("--mach: {e}"))?;
    let ks = match &args.k {
        Some(s) => parse_list("--k", s)?,
        None => pf.k.clone().ok_or_else(|| anyhow!("{label}: no 'k' in the panel file; give --k"))?,
    };
    aeroplant_dlm::check_k(&ks).map_err(|e| anyhow!("--k: {e}"))?;
    let b = pf.b_ref_semichord.ok_or_else(|| anyhow!("{label}: no 'b_ref_semichord' in the panel file"))?;
    if ext == "op4" && ks.len() > 99 {
        bail!("--k: at most 99 k values in an .op4 (QJJ01..QJJ99), got {}", ks.len());
    }
    let t0 = Instant::now();
    let aic = Aic::new(&set, mach, b, opts)?;
    let n = set.len();
    let mut qs = Vec::with_capacity(ks.len());
    for &k in &ks {
        qs.push(aic.qjj(k)?);
    }
    let bytes = if ext == "npz" { npz_bytes(&ks, mach, &qs)? } else { op4_bytes("QJJ", &qs)? };
    let mut st = Staged::new();
    st.stage(out, &bytes)?;
    st.commit()?;
    Ok(format!(
        "wrote {} (Q_jj: {n} panels, Mach {mach}, {} k values, {:?} spanwise, {:?} integrals, {:.1} s)\n",
        out.display(),
        ks.len(),
        opts.spanwise,
        opts.approx,
        t0.elapsed().as_secs_f64()
    ))
}

fn npz_bytes(ks: &[f64], mach: f64, qs: &[DMatrix<Complex<f64>>]) -> Result<Vec<u8>> {
    use std::io::Write;
    let n = qs.first().map_or(0, |q| q.nrows());
    let mut data = Vec::with_capacity(qs.len() * n * n);
    for q in qs {
        for i in 0..n {
            for j in 0..n {
                data.push(q[(i, j)]);
            }
        }
    }
    let mut z = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let o = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(data.len() * 16 > u32::MAX as usize / 2);
    for (name, bytes) in [
        ("k", super::export::npy_f64(&[ks.len()], ks)),
        ("mach", super::export::npy_f64(&[], &[mach])),
        ("Qjj", super::export::npy_c128(&[qs.len(), n, n], &data)),
    ] {
        z.start_file(format!("{name}.npy"), o)?;
        z.write_all(&bytes)?;
    }
    Ok(z.finish()?.into_inner())
}

fn op4_bytes(prefix: &str, qs: &[DMatrix<Complex<f64>>]) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    for (i, q) in qs.iter().enumerate() {
        op4::write_ascii(&mut buf, &format!("{prefix}{:02}", i + 1), 1, &Op4Data::Complex(q.clone()))?;
    }
    Ok(buf)
}

/// One Mach set to compute: its label, Mach, k list and matrix names.
struct SetPlan {
    label: String,
    mach: f64,
    k: Vec<f64>,
    qhh: Vec<String>,
    qhc: Vec<String>,
    qhg: Vec<String>,
    new: bool,
}

fn generalize(args: &DlmArgs, opts: AicOptions) -> Result<String> {
    let dir = &args.input;
    let machs = match &args.mach {
        Some(list) => {
            let v = parse_list("--mach", list)?;
            for &m in &v {
                aeroplant_dlm::check_mach(m).map_err(|e| anyhow!("--mach: {e}"))?;
            }
            Some(v)
        }
        None => None,
    };
    let case = crate::io::case::load_case(dir)?;
    let manifest = dir.join("manifest.toml");
    let ae = case.aero.as_ref().ok_or_else(|| anyhow!("{}: no [aero] table to generalize", manifest.display()))?;
    let panels_path = dir.join("dlm/panels.json");
    let nw_path = dir.join("dlm/normalwash.op4");
    let (pf, set) = read_panels(&panels_path)?;
    let b = case.reference.b_semichord;
    if let Some(bp) = pf.b_ref_semichord {
        if (bp - b).abs() > 1e-9 * b {
            bail!(
                "{}: b_ref_semichord = {bp} disagrees with {} [reference] b_ref_semichord = {b}",
                panels_path.display(),
                manifest.display()
            );
        }
    }
    let nw = Op4File::read(&nw_path)?;
    let real = |name: &str| -> Result<DMatrix<f64>> {
        let m = nw.get(name)?;
        Ok(m.to_real()?)
    };
    let (d1, d2, gl) = (real("D1")?, real("D2")?, real("GL")?);
    let (nm, nc) = (case.modes.len(), case.surfaces.len());
    let nwp = nw_path.display();
    if gl.ncols() != nm {
        bail!("{nwp}: GL is {}x{}, but the case has {nm} modes", gl.nrows(), gl.ncols());
    }
    if d1.ncols() != nm + nc {
        bail!("{nwp}: D1 is {}x{}, but the case has {nm} modes and {nc} controls", d1.nrows(), d1.ncols());
    }
    let x_cg = match (args.x_cg, &ae.gust) {
        (Some(x), _) => x,
        (None, None) => 0.0,
        (None, Some(_)) => cg_from_manifest(&manifest)?,
    };
    let gen = Generalizer::new(&set, d1, d2, gl, b, x_cg).map_err(|e| anyhow!("{nwp}: {e}"))?;

    // The Mach sets to compute.
    let mut plans: Vec<SetPlan> = Vec::new();
    let from_case = |s: &crate::io::case::AeroMachSet| SetPlan {
        label: s.label.clone(),
        mach: s.mach,
        k: s.k.clone(),
        qhh: s.qhh_names.clone(),
        qhc: s.qhc_names.clone(),
        qhg: s.qhg_names.clone(),
        new: false,
    };
    match &machs {
        None => plans.extend(ae.sets.iter().map(from_case)),
        Some(list) => {
            let mut letter = b'a';
            for &m in list {
                if let Some(s) = ae.sets.iter().find(|s| (s.mach - m).abs() <= 1e-9) {
                    plans.push(from_case(s));
                } else {
                    let p = &ae.sets[0];
                    let l = letter as char;
                    letter += 1;
                    let names = |pre: &str| (1..=p.k.len()).map(|i| format!("{pre}{l}{i:02}")).collect::<Vec<_>>();
                    plans.push(SetPlan {
                        label: format!("aero.M{}", format!("{m:.3}").replace('.', "_")),
                        mach: m,
                        k: p.k.clone(),
                        qhh: names("QHH"),
                        qhc: if nc > 0 { names("QHC") } else { Vec::new() },
                        qhg: if ae.gust.is_some() { names("QHG") } else { Vec::new() },
                        new: true,
                    });
                }
            }
        }
    }

    let sign = ae.sign.to_internal();
    let gust_cols: Vec<usize> = match &ae.gust {
        Some(g) => g.axes.iter().map(|a| if *a == crate::model::GustAxis::Vertical { 0 } else { 1 }).collect(),
        None => Vec::new(),
    };
    let t0 = Instant::now();
    let mut aero_buf = Vec::new();
    let mut gust_buf = Vec::new();
    let mut report = String::new();
    for p in &plans {
        let aic = Aic::new(&set, p.mach, b, opts).map_err(|e| anyhow!("[{}] mach: {e}", p.label))?;
        aeroplant_dlm::check_k(&p.k).map_err(|e| anyhow!("[{}] {e}", p.label))?;
        for (i, &k) in p.k.iter().enumerate() {
            let qw = aic.qjj_times(k, &gen.all_normalwash(k))?;
            let f = gen.from_products(k, &qw);
            let scaled = |m: &DMatrix<Complex<f64>>| m.map(|z| z * sign);
            op4::write_ascii(&mut aero_buf, &p.qhh[i], 1, &Op4Data::Complex(scaled(&f.qhh)))?;
            if !p.qhc.is_empty() {
                op4::write_ascii(&mut aero_buf, &p.qhc[i], 2, &Op4Data::Complex(scaled(&f.qhc)))?;
            }
            if !p.qhg.is_empty() {
                let g = DMatrix::from_fn(nm, gust_cols.len(), |r, c| f.qhg[(r, gust_cols[c])] * sign);
                op4::write_ascii(&mut gust_buf, &p.qhg[i], 2, &Op4Data::Complex(g))?;
            }
        }
        let _ = writeln!(
            report,
            "[{}] Mach {}: {} k values ({} .. {}), {} panels",
            p.label,
            p.mach,
            p.k.len(),
            p.k.first().copied().unwrap_or(0.0),
            p.k.last().copied().unwrap_or(0.0),
            set.len()
        );
    }

    let out_dir = args.output.clone().unwrap_or_else(|| dir.join("dlm/generated"));
    std::fs::create_dir_all(&out_dir).with_context(|| format!("{}: cannot create", out_dir.display()))?;
    let file_name = |p: &Path| p.file_name().map(PathBuf::from).unwrap_or_else(|| PathBuf::from("aero.op4"));
    let mut st = Staged::new();
    let aero_out = out_dir.join(file_name(&ae.file));
    st.stage(&aero_out, &aero_buf)?;
    let mut wrote = vec![aero_out.display().to_string()];
    if let Some(g) = &ae.gust {
        let gust_out = out_dir.join(file_name(&g.file));
        st.stage(&gust_out, &gust_buf)?;
        wrote.push(gust_out.display().to_string());
    }
    let new_sets: Vec<&SetPlan> = plans.iter().filter(|p| p.new).collect();
    let mut toml_text = String::new();
    if !new_sets.is_empty() {
        let list = |v: &[String]| format!("[{}]", v.iter().map(|s| format!("\"{s}\"")).collect::<Vec<_>>().join(", "));
        for p in &new_sets {
            let _ = writeln!(toml_text, "[{}]\nmach = {}\nqhh_names = {}", p.label, p.mach, list(&p.qhh));
            if !p.qhc.is_empty() {
                let _ = writeln!(toml_text, "qhc_names = {}", list(&p.qhc));
            }
            if !p.qhg.is_empty() {
                let _ = writeln!(toml_text, "qhg_names = {}", list(&p.qhg));
            }
            toml_text.push('\n');
        }
        let sets_out = out_dir.join("aero_sets.toml");
        st.stage(&sets_out, toml_text.as_bytes())?;
        wrote.push(sets_out.display().to_string());
    }
    st.commit()?;
    let _ = writeln!(
        report,
        "{:?} spanwise, {:?} integrals, gust front at x = {x_cg} m (panel frame), {:.1} s",
        opts.spanwise,
        opts.approx,
        t0.elapsed().as_secs_f64()
    );
    for w in wrote {
        let _ = writeln!(report, "wrote {w}");
    }
    if !toml_text.is_empty() {
        let _ = writeln!(report, "add to {} (also in aero_sets.toml):\n{toml_text}", manifest.display());
    }
    Ok(report)
}

fn cg_from_manifest(manifest: &Path) -> Result<f64> {
    let text = std::fs::read_to_string(manifest).with_context(|| format!("{}: cannot read", manifest.display()))?;
    let t: toml::Table =
        text.parse().map_err(|e: toml::de::Error| anyhow!("{}: {}", manifest.display(), e.message()))?;
    t.get("mass")
        .and_then(|m| m.get("cg_from_nose_x_aft"))
        .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
        .filter(|x| x.is_finite())
        .ok_or_else(|| {
            anyhow!(
                "{}: [mass] cg_from_nose_x_aft: missing (the gust phase needs the c.g. in the panel frame; or give --x-cg)",
                manifest.display()
            )
        })
}
