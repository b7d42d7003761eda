//! `aeroplant assemble` (case → model artifact) and `aeroplant export` (artifact → `.npz` for
//! numpy/python-control, or plain JSON).

use std::io::Write;
use std::path::Path;

use anyhow::{bail, Context, Result};
use nalgebra::DMatrix;

use crate::artifact::ModelArtifact;
use crate::cli::model_args::{self, ModelArgs};

/// Assemble a case into an artifact; also returns the fit's choices and the gate's lines.
pub fn assemble_artifact(case_dir: &Path, args: &ModelArgs) -> Result<(ModelArtifact, Vec<String>)> {
    let l = model_args::load(case_dir)?;
    let b = model_args::assemble(&l, args)?;
    Ok((crate::spec::artifact(case_dir, &l, &b), b.notes()))
}

fn npy_shape(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        dims => format!("({})", dims.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// One `.npy` array (C order).
pub(crate) fn npy_f64(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let mut out = npy_header("<f8", &npy_shape(shape));
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// One complex128 `.npy` array (C order; each value re, im).
pub(crate) fn npy_c128(shape: &[usize], data: &[nalgebra::Complex<f64>]) -> Vec<u8> {
    let mut out = npy_header("<c16", &npy_shape(shape));
    out.reserve(data.len() * 16);
    for z in data {
        out.extend_from_slice(&z.re.to_le_bytes());
        out.extend_from_slice(&z.im.to_le_bytes());
    }
    out
}

fn npy_str(items: &[String]) -> Vec<u8> {
    let width = items.iter().map(|s| s.chars().count()).max().unwrap_or(1).max(1);
    let mut out = npy_header(&format!("<U{width}"), &format!("({},)", items.len()));
    for s in items {
        let mut n = 0;
        for ch in s.chars() {
            out.extend_from_slice(&(ch as u32).to_le_bytes());
            n += 1;
        }
        for _ in n..width {
            out.extend_from_slice(&0u32.to_le_bytes());
        }
    }
    out
}

fn npy_header(descr: &str, shape: &str) -> Vec<u8> {
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // magic(6) + version(2) + len(2) + dict + '\n' must be a multiple of 64
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

fn rows(m: &DMatrix<f64>) -> Vec<f64> {
    (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)])).collect()
}

/// Write the artifact as `.npz`: A, B, C, D, the name and unit arrays, surfaces, trim scalars.
pub fn write_npz(a: &ModelArtifact, path: &Path) -> Result<()> {
    let m = &a.model;
    let file = std::fs::File::create(path).with_context(|| format!("{}: cannot create", path.display()))?;
    let mut z = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    let mut put = |name: &str, bytes: Vec<u8>| -> Result<()> {
        z.start_file(format!("{name}.npy"), opts)?;
        z.write_all(&bytes)?;
        Ok(())
    };
    for (name, mat) in [("A", &m.a), ("B", &m.b), ("C", &m.c), ("D", &m.d)] {
        put(name, npy_f64(&[mat.nrows(), mat.ncols()], &rows(mat)))?;
    }
    let names = |v: &[crate::statespace::Signal]| v.iter().map(|s| s.name.clone()).collect::<Vec<_>>();
    let units = |v: &[crate::statespace::Signal]| v.iter().map(|s| s.unit.clone()).collect::<Vec<_>>();
    put("state_names", npy_str(&names(&m.states)))?;
    put("state_units", npy_str(&units(&m.states)))?;
    put("input_names", npy_str(&names(&m.inputs)))?;
    put("input_units", npy_str(&units(&m.inputs)))?;
    put("output_names", npy_str(&names(&m.outputs)))?;
    put("output_units", npy_str(&units(&m.outputs)))?;
    put("surfaces", npy_str(&m.surfaces))?;
    put("scenario", npy_str(std::slice::from_ref(&m.scenario)))?;
    put("case_hash", npy_str(std::slice::from_ref(&a.provenance.case_hash)))?;
    let t = &m.trim;
    for (name, v) in [
        ("V", t.v_m_s),
        ("rho", t.rho_kg_m3),
        ("q", t.q_pa),
        ("mach", t.mach),
        ("alpha0", t.alpha0_rad),
        ("theta0", t.theta0_rad),
        ("g", t.g_m_s2),
    ] {
        put(name, npy_f64(&[], &[v]))?;
    }
    z.finish()?;
    Ok(())
}

/// `aeroplant export MODEL --format npz|json -o OUT`.
pub fn export(model: &Path, format: &str, out: &Path) -> Result<()> {
    let a = ModelArtifact::read(model)?;
    match format {
        "npz" => write_npz(&a, out),
        "json" => {
            let m = &a.model;
            let v = serde_json::json!({
                "A": (0..m.a.nrows()).map(|i| m.a.row(i).iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
                "B": (0..m.b.nrows()).map(|i| m.b.row(i).iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
                "C": (0..m.c.nrows()).map(|i| m.c.row(i).iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
                "D": (0..m.d.nrows()).map(|i| m.d.row(i).iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
                "states": m.states, "inputs": m.inputs, "outputs": m.outputs, "surfaces": m.surfaces,
                "scenario": m.scenario, "trim": m.trim, "provenance": a.provenance,
            });
            std::fs::write(out, serde_json::to_string_pretty(&v)?)
                .with_context(|| format!("{}: cannot write", out.display()))
        }
        other => bail!("--format: unknown format '{other}' (expected npz or json)"),
    }
}
