//! The matrices of a case: the generalized structure (MHH, KHH, BHH, MHC), the `[[sensors]]`
//! mode shapes and the tabulated aerodynamics of every Mach set (QHH, QHC, QHG per k), read from
//! the OP4 files the manifest names and checked against the case (shapes, finite values, a
//! positive definite mass matrix) into [`CaseMatrices`]. Every error is one line naming the
//! file and the matrix.

use std::path::{Path, PathBuf};

use nalgebra::{Complex, DMatrix};
use thiserror::Error;

use super::op4::{Op4Error, Op4File};
use crate::model::{Case, CaseMatrices, MachTable, ModeKind, SensorShape, Structure};
use crate::rfa::{GafTable, RfaError};

/// A case's matrices could not be loaded. `Display` is one line naming the file and the matrix.
#[derive(Debug, Error)]
pub enum MatrixError {
    #[error(transparent)]
    Op4(#[from] Op4Error),
    #[error("{file}: matrix {matrix}: {message}")]
    Matrix { file: PathBuf, matrix: String, message: String },
    /// The Mach set's Q(ik) blocks do not make a table (k list, sizes).
    #[error("{file}: RFA fit of {what}: {err}")]
    Table { file: PathBuf, what: String, err: RfaError },
    #[error("case '{case}': {message}")]
    Case { case: String, message: String },
}

fn real(file: &Op4File, path: &Path, name: &str, rows: usize, cols: usize) -> Result<DMatrix<f64>, MatrixError> {
    let m = file.get(name)?.to_real()?;
    if m.shape() != (rows, cols) {
        return Err(MatrixError::Matrix {
            file: path.to_path_buf(),
            matrix: name.to_string(),
            message: format!(
                "is {}x{} but the case needs {rows}x{cols} (modes x {})",
                m.nrows(),
                m.ncols(),
                if cols == rows { "modes" } else { "controls" }
            ),
        });
    }
    check_finite(path, name, m.iter().copied())?;
    Ok(m)
}

fn check_finite(path: &Path, name: &str, mut it: impl Iterator<Item = f64>) -> Result<(), MatrixError> {
    if let Some(pos) = it.position(|x| !x.is_finite()) {
        return Err(MatrixError::Matrix {
            file: path.to_path_buf(),
            matrix: name.to_string(),
            message: format!("non-finite value at column-major position {pos}"),
        });
    }
    Ok(())
}

/// Load the structural matrices and the tabulated Q of every Mach set.
pub fn load_matrices(case: &Case) -> Result<CaseMatrices, MatrixError> {
    let case_err = |m: String| MatrixError::Case { case: case.name.clone(), message: m };
    let st = case.structure.as_ref().ok_or_else(|| case_err("no [structure] section".into()))?;
    let ae = case.aero.as_ref().ok_or_else(|| case_err("no [aero] section".into()))?;
    let n = case.modes.len();
    let nc = case.surfaces.len();
    let sf = Op4File::read(&st.file)?;
    let has = |nm: &str| st.matrices.iter().any(|m| m == nm) || sf.get(nm).is_ok();
    let m = real(&sf, &st.file, "MHH", n, n)?;
    let k = real(&sf, &st.file, "KHH", n, n)?;
    let c = if has("BHH") {
        real(&sf, &st.file, "BHH", n, n)?
    } else {
        // modal damping from [[modes]] damping_zeta or [structure] structural_damping_zeta
        DMatrix::from_fn(n, n, |i, j| {
            let md = &case.modes[i];
            if i != j || md.kind == ModeKind::Rigid {
                return 0.0;
            }
            let zeta = md.damping_zeta.or(st.damping_zeta).unwrap_or(0.0);
            2.0 * zeta * (2.0 * std::f64::consts::PI * md.freq_hz) * m[(i, i)]
        })
    };
    let m_c = if nc > 0 && has("MHC") { real(&sf, &st.file, "MHC", n, nc)? } else { DMatrix::zeros(n, nc) };
    // Mass must be invertible (Cholesky of the symmetric part as the check).
    if m.clone().cholesky().is_none() {
        return Err(MatrixError::Matrix {
            file: st.file.clone(),
            matrix: "MHH".into(),
            message: "is not symmetric positive definite (singular or indefinite mass matrix)".into(),
        });
    }
    let af = Op4File::read(&ae.file)?;
    let sign = ae.sign.to_internal();
    let gust_file = match &ae.gust {
        Some(g) => Some((Op4File::read(&g.file)?, g)),
        None => None,
    };
    let sensors = load_sensors(case, n)?;
    let mut aero = Vec::new();
    for set in &ae.sets {
        if !set.qhc_names.is_empty() && nc == 0 {
            return Err(case_err(format!("[{}] qhc_names given but the case has no [[controls]]", set.label)));
        }
        if set.qhc_names.is_empty() && nc > 0 {
            return Err(case_err(format!("[{}] the case has {nc} controls but no qhc_names", set.label)));
        }
        let mut blocks = Vec::with_capacity(set.k.len());
        for (i, name) in set.qhh_names.iter().enumerate() {
            let qhh = af.get(name)?.to_complex();
            if qhh.shape() != (n, n) {
                return Err(MatrixError::Matrix {
                    file: ae.file.clone(),
                    matrix: name.clone(),
                    message: format!("is {}x{} but the case has {n} modes", qhh.nrows(), qhh.ncols()),
                });
            }
            let mut q = DMatrix::zeros(n, n + nc);
            q.view_mut((0, 0), (n, n)).copy_from(&qhh);
            if nc > 0 {
                let qn = &set.qhc_names[i];
                let qhc = af.get(qn)?.to_complex();
                if qhc.shape() != (n, nc) {
                    return Err(MatrixError::Matrix {
                        file: ae.file.clone(),
                        matrix: qn.clone(),
                        message: format!(
                            "is {}x{} but the case has {n} modes and {nc} controls",
                            qhc.nrows(),
                            qhc.ncols()
                        ),
                    });
                }
                q.view_mut((0, n), (n, nc)).copy_from(&qhc);
            }
            for (idx, z) in q.iter().enumerate() {
                if !(z.re.is_finite() && z.im.is_finite()) {
                    return Err(MatrixError::Matrix {
                        file: ae.file.clone(),
                        matrix: name.clone(),
                        message: format!("non-finite entry ({}, {}) at k = {}", idx % n, idx / n, set.k[i]),
                    });
                }
            }
            if let Some((gf, gspec)) = &gust_file {
                let gn = &set.qhg_names[i];
                let qhg = gf.get(gn)?.to_complex();
                let ng = gspec.axes.len();
                if qhg.shape() != (n, ng) {
                    return Err(MatrixError::Matrix {
                        file: gspec.file.clone(),
                        matrix: gn.clone(),
                        message: format!(
                            "is {}x{} but the case has {n} modes and {ng} gust columns",
                            qhg.nrows(),
                            qhg.ncols()
                        ),
                    });
                }
                if let Some(idx) = qhg.iter().position(|z| !(z.re.is_finite() && z.im.is_finite())) {
                    return Err(MatrixError::Matrix {
                        file: gspec.file.clone(),
                        matrix: gn.clone(),
                        message: format!("non-finite entry ({}, {}) at k = {}", idx % n, idx / n, set.k[i]),
                    });
                }
                let mut qg = DMatrix::zeros(n, n + nc + ng);
                qg.view_mut((0, 0), (n, n + nc)).copy_from(&q);
                qg.view_mut((0, n + nc), (n, ng)).copy_from(&qhg);
                q = qg;
            }
            blocks.push(q * Complex::new(sign, 0.0));
        }
        let table = GafTable::new(set.k.clone(), blocks).map_err(|err| MatrixError::Table {
            file: ae.file.clone(),
            what: set.label.clone(),
            err,
        })?;
        aero.push(MachTable { label: set.label.clone(), mach: set.mach, table });
    }
    Ok(CaseMatrices {
        structure: Structure { m, c, k, m_c, sensors },
        gusts: ae.gust.as_ref().map(|g| g.axes.clone()).unwrap_or_default(),
        aero,
        structure_file: st.file.clone(),
        aero_file: ae.file.clone(),
    })
}

/// The `[[sensors]]` mode shapes (6 × n real each), files read once each.
fn load_sensors(case: &Case, n: usize) -> Result<Vec<SensorShape>, MatrixError> {
    let mut files: Vec<(PathBuf, Op4File)> = Vec::new();
    let mut out = Vec::with_capacity(case.sensors.len());
    for s in &case.sensors {
        if !files.iter().any(|(p, _)| *p == s.file) {
            files.push((s.file.clone(), Op4File::read(&s.file)?));
        }
        let f = &files.iter().find(|(p, _)| *p == s.file).expect("just read").1;
        let m = f.get(&s.matrix)?.to_real()?;
        if m.shape() != (6, n) {
            return Err(MatrixError::Matrix {
                file: s.file.clone(),
                matrix: s.matrix.clone(),
                message: format!(
                    "is {}x{} but sensor '{}' needs 6x{n} (ux, uy, uz, rx, ry, rz x modes)",
                    m.nrows(),
                    m.ncols(),
                    s.name
                ),
            });
        }
        check_finite(&s.file, &s.matrix, m.iter().copied())?;
        out.push(SensorShape { name: s.name.clone(), phs: m });
    }
    Ok(out)
}
