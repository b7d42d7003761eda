//! `aeroplant fmu MODEL -o plant.fmu [--config plant.toml] [--rate HZ] [--fmi 2]`: the plant as
//! an FMI 2.0 Co-Simulation unit for Linux x86-64 (see [`crate::fmu`] and `docs/fmu.md`).
//!
//! The plant is built exactly as `aeroplant simulate` builds it ([`super::simulate::build_plant`]),
//! so a refused model or config is refused here with the same one-line message, and the FMU's
//! setup is that plant's. The archive holds `modelDescription.xml`,
//! `binaries/linux64/aeroplant.so` (the `aeroplant-fmu` cdylib) and `resources/model.json` (the
//! artifact, byte for byte) with `resources/fmu.json` (step and actuator settings).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};

use super::simulate::{build_plant, SimOptions};
use crate::fmu::{model_description, FmuSetup, MODEL_FILE, MODEL_IDENTIFIER, SETUP_FILE};

/// Environment variable naming the FMU binary (`libaeroplant_fmu.so`) to package.
pub const LIB_ENV: &str = "AEROPLANT_FMU_LIB";
/// File name cargo gives the `aeroplant-fmu` cdylib.
pub const LIB_NAME: &str = "libaeroplant_fmu.so";

/// The cdylib to package: `$AEROPLANT_FMU_LIB`, else `libaeroplant_fmu.so` next to this executable
/// (cargo puts both in `target/<profile>/`).
pub fn find_library() -> Result<PathBuf> {
    let (path, how) = match std::env::var_os(LIB_ENV) {
        Some(p) => (PathBuf::from(p), format!("set by {LIB_ENV}")),
        None => {
            let exe = std::env::current_exe().context("cannot locate the aeroplant executable")?;
            let dir = exe.parent().ok_or_else(|| anyhow!("{}: no parent directory", exe.display()))?;
            (dir.join(LIB_NAME), "next to the aeroplant executable".to_string())
        }
    };
    if !path.is_file() {
        bail!(
            "{}: FMU binary not found ({how}); build it with `cargo build --release -p aeroplant-fmu --lib` (same profile \
             as this aeroplant) or set {LIB_ENV} to its path",
            path.display()
        );
    }
    Ok(path)
}

/// What [`export_fmu`] wrote.
pub struct FmuSummary {
    pub bytes: u64,
    pub guid: String,
    pub n_inputs: usize,
    pub n_outputs: usize,
    pub dt_s: f64,
}

/// Builds the plant, writes the `.fmu`. `fmi` is the `--fmi` version (only 2).
pub fn export_fmu(model: &Path, opts: &SimOptions<'_>, fmi: u32, output: &Path) -> Result<FmuSummary> {
    if fmi != 2 {
        bail!("--fmi: only FMI 2 (2.0 Co-Simulation) is supported, got {fmi}");
    }
    let (art, _cfg, plant) = build_plant(model, opts)?;
    let setup = FmuSetup::from_plant(&art, &plant);
    let xml = model_description(&art, &plant, &setup);
    let lib_path = find_library()?;
    let lib = std::fs::read(&lib_path).with_context(|| format!("{}: cannot read", lib_path.display()))?;
    let artifact = std::fs::read(model).with_context(|| format!("{}: cannot read", model.display()))?;
    let setup_json = setup.to_json();
    let files: [(String, &[u8]); 4] = [
        ("modelDescription.xml".into(), xml.as_bytes()),
        (format!("binaries/linux64/{MODEL_IDENTIFIER}.so"), &lib),
        (format!("resources/{MODEL_FILE}"), &artifact),
        (format!("resources/{SETUP_FILE}"), setup_json.as_bytes()),
    ];
    write_zip(output, &files).map_err(|e| anyhow!("{}: {e}", output.display()))?;
    let bytes = std::fs::metadata(output).map(|m| m.len()).unwrap_or(0);
    Ok(FmuSummary {
        bytes,
        guid: setup.guid(),
        // The FMU's inputs: a command per surface and a velocity per gust axis.
        n_inputs: plant.n_inputs() + plant.gusts().len(),
        n_outputs: plant.n_outputs(),
        dt_s: plant.dt_s(),
    })
}

fn write_zip(output: &Path, files: &[(String, &[u8])]) -> std::result::Result<(), String> {
    let tmp = output.with_extension("fmu.partial");
    let f = std::fs::File::create(&tmp).map_err(|e| format!("cannot create: {e}"))?;
    let mut z = zip::ZipWriter::new(f);
    // The .so must be executable once unpacked (importers dlopen it from an extracted copy).
    for (name, data) in files {
        let mode = if name.ends_with(".so") { 0o755 } else { 0o644 };
        let o = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .unix_permissions(mode);
        z.start_file(name.as_str(), o).map_err(|e| e.to_string())?;
        z.write_all(data).map_err(|e| e.to_string())?;
    }
    z.finish().map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, output).map_err(|e| format!("cannot write: {e}"))
}
