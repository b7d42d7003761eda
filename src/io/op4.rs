//! NASTRAN OUTPUT4 (OP4) matrix files: this module owns reading them into dense nalgebra
//! matrices, and every diagnosis of a malformed file.
//!
//! # What is implemented
//!
//! **Layout of a matrix** (ASCII and binary alike): a header (NCOL, NROW, NF = form, NTYPE = type
//! code, NAME), then column records `ICOL, IROW, NW, data…`, closed by the end-of-matrix record
//! whose ICOL is NCOL+1. That record's dummy value is skipped unchecked: MSC NASTRAN writes it in
//! the format of another matrix (an `E22.15` value closing a `1P,3E23.16` matrix), and writers
//! disagree on its NW. Columns may come in any order (pyNastran writes sparse columns in COO
//! order); a column without a record is zero. A file holds any number of
//! matrices, one after another; names may repeat (NASTRAN writes 30 blocks all called `QHH`), so
//! matrices are kept in file order and [`Op4File::get`] selects `QHH#3` for the third of them.
//!
//! **Type codes** (NTYPE): 1 = real single, 2 = real double, 3 = complex single, 4 = complex
//! double. Anything else is an error. Values are returned as `f64` (single precision is widened
//! exactly).
//!
//! **Forms** (NF) are recorded, never interpreted, with one exception: form 8 (identity) with no
//! column records at all is returned as the identity. Symmetric form 6 is returned exactly as
//! stored: nothing is mirrored, even when only a triangle is stored (the caller decides).
//!
//! **Column record kinds**, decided per record by IROW:
//! - *dense* (IROW > 0): NW words of data are the consecutive rows IROW, IROW+1, … of column ICOL
//!   (rows outside the run are zero, columns without a record are zero);
//! - *sparse* (IROW = 0): the NW words are a sequence of strings, each a string header then L
//!   words of data for consecutive rows. The string header is, for a non-BIGMAT matrix, one word
//!   `IS = IROW + 65536·(L+1)` (so `L = IS/65536 − 1`, `IROW = IS − 65536·(L+1)`), and for a
//!   BIGMAT matrix two words `L+1, IROW`. BIGMAT is signalled by a negative NROW in the header
//!   (`|NROW|` is the row count) and is implied when the matrix has more than 65535 rows.
//!
//! **Word counts.** In binary files NW and L count machine words: with 4-byte words a real single
//! value is 1 word, real double and complex single 2, complex double 4; with 8-byte words (header
//! record of 48 bytes, written by 64-bit-integer NASTRAN builds) every real number is an 8-byte
//! float, one word. In ASCII files, dense NW counts the numbers written (so a complex double column
//! of 10 rows has NW = 20), while the sparse L and NW keep the binary 4-byte word units (a real
//! double value is 2 words, one number), as MSC NASTRAN writes them.
//!
//! **Binary**: Fortran unformatted sequential records, `marker, payload, marker`. The byte order
//! (little or big endian), the record-marker size (4 or 8 bytes) and the word size (4 or 8 bytes:
//! header record of 24 = 4 words + 8-character name, or 48 = 4 words + 16-character name) are
//! detected from the first record. Every record's two markers must agree, and a column record's
//! length must be exactly `(3 + NW)` words.
//!
//! **ASCII**: the header line is `%8d%8d%8d%8d%-8s` followed by a Fortran format such as
//! `1P,3E23.16` or `1P,5E16.9` (default `5E16.9` when absent); integer records are `%8d` fields.
//! Numbers are read by the field width of that format, not by whitespace, because NASTRAN lets
//! them touch (`-7.207785778E-04-2.555991306E-05`); a field cut short by the end of its line, a
//! field that holds an integer, and characters after the last needed field are errors. Each column
//! and each sparse string starts on a new line. Accepted spellings: `E` or `D` exponents, Fortran's exponent without letter for three
//! digits (`1.0+100`), `NaN`/`Inf`. Line ends may be LF or CRLF; blank lines between matrices and
//! at the end are ignored.
//!
//! # Robustness
//!
//! No input can make the reader panic or allocate more than its size justifies: every index is
//! checked, matrix storage is allocated only after the whole matrix has been parsed, and a
//! declared size above [`DEFAULT_MAX_ELEMENTS`] (or the limit given to
//! [`Op4File::from_bytes_with_limit`]) is an error. Every error names the file, the matrix (name
//! and 1-based ordinal in the file) and the record: the ASCII line number or the binary byte
//! offset. Row indices beyond NROW, column indices beyond NCOL, unknown type codes, record lengths
//! that disagree with their headers, and truncation are all errors. NaN values are data and are
//! returned as read (rejecting them is the case loader's business).

use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::{Complex, DMatrix};

/// Largest `nrows * ncols` accepted by [`Op4File::read`] and [`Op4File::from_bytes`]: 1e8
/// elements (0.8 GB real, 1.6 GB complex once allocated). Matrices are returned dense, so a larger
/// one is refused before anything is allocated; [`Op4File::from_bytes_with_limit`] takes another
/// limit.
pub const DEFAULT_MAX_ELEMENTS: usize = 100_000_000;

/// Numbers of a matrix, column-major as stored in the file.
#[derive(Debug, Clone, PartialEq)]
pub enum Op4Data {
    Real(DMatrix<f64>),
    Complex(DMatrix<Complex<f64>>),
}

/// How the column data of a matrix were encoded in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op4Storage {
    /// Only dense column records (IROW > 0).
    Dense,
    /// At least one sparse column record with one-word string headers (non-BIGMAT).
    Sparse,
    /// At least one sparse column record with two-word string headers (BIGMAT).
    BigMat,
    /// No column record at all (null matrix, or identity for form 8).
    NoData,
}

/// How the file was encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op4Encoding {
    Ascii,
    Binary {
        big_endian: bool,
        /// Size of the Fortran record markers: 4 or 8 bytes.
        marker_bytes: u8,
        /// Size of the integer words and of the word unit of NW / L: 4 or 8 bytes.
        word_bytes: u8,
    },
}

/// One matrix of an OP4 file.
#[derive(Debug, Clone, PartialEq)]
pub struct Op4Matrix {
    /// Name as written in the file, trailing blanks removed.
    pub name: String,
    pub nrows: usize,
    pub ncols: usize,
    /// NASTRAN form code (1 square, 2 rectangular, 6 symmetric, 8 identity, …), as written.
    pub form: i32,
    /// 1 real single, 2 real double, 3 complex single, 4 complex double.
    pub type_code: i32,
    pub data: Op4Data,
    /// 1-based position of this matrix in the file.
    pub ordinal: usize,
    /// 1-based count of this name so far in the file (`QHH#3` has occurrence 3).
    pub occurrence: usize,
    pub storage: Op4Storage,
    /// The file (label) the matrix was read from, for error messages.
    pub file: PathBuf,
}

/// All matrices of one OP4 file, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Op4File {
    pub path: PathBuf,
    pub matrices: Vec<Op4Matrix>,
    pub encoding: Op4Encoding,
}

/// Where in the file a problem was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Op4Location {
    /// 1-based ASCII line number.
    Line(usize),
    /// 0-based byte offset of a binary record (its leading marker) or field.
    Byte(usize),
}

impl fmt::Display for Op4Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Op4Location::Line(n) => write!(f, "line {n}"),
            Op4Location::Byte(n) => write!(f, "byte {n}"),
        }
    }
}

/// Errors of the OP4 reader. Every variant's Display names the file.
#[derive(Debug, thiserror::Error)]
pub enum Op4Error {
    #[error("{}: cannot read file: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    /// The file as a whole is unusable (empty, no matrix).
    #[error("{}: {reason}", path.display())]
    File { path: PathBuf, reason: String },
    /// A malformed matrix: `record` says which record, e.g. `column 7 record at byte 1234` or
    /// `line 57 (column 7 data)`.
    #[error("{}: matrix {name} (#{ordinal}): {record}: {reason}", path.display())]
    Matrix { path: PathBuf, name: String, ordinal: usize, record: String, location: Op4Location, reason: String },
    #[error("{}: no matrix {selector:?}: {reason}; the file holds: {holds}", path.display())]
    NotFound { path: PathBuf, selector: String, reason: String, holds: String },
    #[error(
        "{}: matrix {name} (#{ordinal}) is complex (type {type_code}) with imaginary part {imag:e} at \
         row {row}, column {col} (1-based); it cannot be used as a real matrix",
        path.display()
    )]
    NotReal { path: PathBuf, name: String, ordinal: usize, type_code: i32, row: usize, col: usize, imag: f64 },
}

impl Op4Matrix {
    /// The matrix as real numbers. A complex matrix converts only when every imaginary part is
    /// exactly zero; otherwise the error names the first offending entry.
    pub fn to_real(&self) -> Result<DMatrix<f64>, Op4Error> {
        match &self.data {
            Op4Data::Real(m) => Ok(m.clone()),
            Op4Data::Complex(m) => {
                for c in 0..m.ncols() {
                    for r in 0..m.nrows() {
                        let v = m[(r, c)];
                        if v.im != 0.0 {
                            return Err(Op4Error::NotReal {
                                path: self.file.clone(),
                                name: self.name.clone(),
                                ordinal: self.ordinal,
                                type_code: self.type_code,
                                row: r + 1,
                                col: c + 1,
                                imag: v.im,
                            });
                        }
                    }
                }
                Ok(m.map(|v| v.re))
            }
        }
    }

    /// The matrix as complex numbers (real matrices get zero imaginary parts).
    pub fn to_complex(&self) -> DMatrix<Complex<f64>> {
        match &self.data {
            Op4Data::Real(m) => m.map(|v| Complex::new(v, 0.0)),
            Op4Data::Complex(m) => m.clone(),
        }
    }

    /// True for type codes 3 and 4.
    pub fn is_complex(&self) -> bool {
        matches!(self.data, Op4Data::Complex(_))
    }

    /// `19x19 complex double, form 1` style description.
    pub fn describe(&self) -> String {
        format!("{}x{} {}, form {}", self.nrows, self.ncols, type_name(self.type_code), self.form)
    }
}

fn type_name(type_code: i32) -> &'static str {
    match type_code {
        1 => "real single",
        2 => "real double",
        3 => "complex single",
        4 => "complex double",
        _ => "unknown type",
    }
}

impl Op4File {
    /// Read and parse an OP4 file (ASCII or binary, detected from the content).
    pub fn read(path: &Path) -> Result<Op4File, Op4Error> {
        let bytes = std::fs::read(path).map_err(|err| Op4Error::Io { path: path.to_path_buf(), err })?;
        Self::from_bytes(&bytes, path)
    }

    /// Parse OP4 content held in memory; `label` names it in errors.
    pub fn from_bytes(bytes: &[u8], label: &Path) -> Result<Op4File, Op4Error> {
        Self::from_bytes_with_limit(bytes, label, DEFAULT_MAX_ELEMENTS)
    }

    /// As [`Op4File::from_bytes`], with a custom limit on `nrows * ncols` per matrix.
    pub fn from_bytes_with_limit(bytes: &[u8], label: &Path, max_elements: usize) -> Result<Op4File, Op4Error> {
        let path = label.to_path_buf();
        if bytes.is_empty() {
            return Err(Op4Error::File {
                path,
                reason: "file is empty (0 bytes): no OP4 header for matrix #1 at byte 0".into(),
            });
        }
        // A UTF-8 byte-order mark (some editors add one) is not part of an ASCII OP4 file.
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        let (encoding, matrices) = match detect_binary(bytes) {
            Some(fmt) => {
                let mats = BinReader::new(bytes, fmt, &path, max_elements).read_all()?;
                (
                    Op4Encoding::Binary {
                        big_endian: fmt.big,
                        marker_bytes: fmt.msize as u8,
                        word_bytes: fmt.wsize as u8,
                    },
                    mats,
                )
            }
            None => {
                if !looks_like_text(bytes) {
                    let shown: Vec<String> = bytes.iter().take(8).map(|b| format!("{b:02x}")).collect();
                    return Err(Op4Error::Matrix {
                        path,
                        name: "?".into(),
                        ordinal: 1,
                        record: "header record at byte 0".into(),
                        location: Op4Location::Byte(0),
                        reason: format!(
                            "not an OP4 file: no binary header record (a record marker of 24 or \
                             48 bytes in either byte order, 4- or 8-byte markers) and not ASCII \
                             text (first bytes: {})",
                            shown.join(" ")
                        ),
                    });
                }
                (Op4Encoding::Ascii, AsciiReader::new(bytes, &path, max_elements).read_all()?)
            }
        };
        if matrices.is_empty() {
            return Err(Op4Error::File { path, reason: "file holds no matrix (only blank lines)".into() });
        }
        Ok(Op4File { path, matrices, encoding })
    }

    /// Select a matrix: `"MHH"` is the first matrix of that name, `"QHH#3"` the third matrix
    /// named QHH (1-based, file order). Names compare ASCII-case-insensitively. The error names
    /// the file and the selector and lists what the file holds.
    pub fn get(&self, selector: &str) -> Result<&Op4Matrix, Op4Error> {
        let not_found = |reason: String| Op4Error::NotFound {
            path: self.path.clone(),
            selector: selector.to_string(),
            reason,
            holds: self.holdings(),
        };
        let (name, nth) = match selector.rsplit_once('#') {
            Some((name, n)) => match n.trim().parse::<usize>() {
                Ok(k) if k >= 1 => (name.trim(), k),
                _ => {
                    return Err(not_found(format!("bad selector: {n:?} after '#' is not a 1-based occurrence number")))
                }
            },
            None => (selector.trim(), 1),
        };
        let same: Vec<&Op4Matrix> = self.matrices.iter().filter(|m| m.name.eq_ignore_ascii_case(name)).collect();
        match same.get(nth - 1) {
            Some(m) => Ok(m),
            None if same.is_empty() => Err(not_found(format!("no matrix is named {name}"))),
            None => Err(not_found(format!(
                "only {} matri{} named {name}",
                same.len(),
                if same.len() == 1 { "x is" } else { "ces are" }
            ))),
        }
    }

    /// All matrices of that name (ASCII-case-insensitive), in file order.
    pub fn matrices_named(&self, name: &str) -> Vec<&Op4Matrix> {
        self.matrices.iter().filter(|m| m.name.eq_ignore_ascii_case(name)).collect()
    }

    /// Names in file order, repeated names once: `MHH (19x19 real double, form 6), QHH ×30 (…)`.
    pub fn holdings(&self) -> String {
        let mut seen: Vec<(&str, usize, &Op4Matrix)> = Vec::new();
        for m in &self.matrices {
            if let Some(e) = seen.iter_mut().find(|e| e.0 == m.name) {
                e.1 += 1;
            } else {
                seen.push((&m.name, 1, m));
            }
        }
        let parts: Vec<String> = seen
            .iter()
            .map(|(name, n, m)| {
                if *n == 1 {
                    format!("{name} ({})", m.describe())
                } else {
                    format!("{name} x{n} (first: {})", m.describe())
                }
            })
            .collect();
        if parts.is_empty() {
            "nothing".into()
        } else {
            parts.join(", ")
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Shared assembly
// ---------------------------------------------------------------------------------------------

/// Header of a matrix being read.
struct Header {
    name: String,
    ordinal: usize,
    ncols: usize,
    nrows: usize,
    form: i32,
    type_code: i32,
    bigmat: bool,
}

impl Header {
    fn complex(&self) -> bool {
        self.type_code >= 3
    }
}

/// A run of consecutive rows in one column; complex values are interleaved re, im.
struct Chunk {
    col: usize,
    row0: usize,
    vals: Vec<f64>,
}

struct Acc {
    chunks: Vec<Chunk>,
    any_dense: bool,
    any_sparse: bool,
}

impl Acc {
    fn new() -> Self {
        Acc { chunks: Vec::new(), any_dense: false, any_sparse: false }
    }
}

/// Check that a run of `nvals` values at 1-based `irow` of 1-based `icol` fits the header.
fn check_run(h: &Header, icol: i64, irow: i64, nvals: usize) -> Result<(usize, usize), String> {
    if irow < 1 {
        return Err(format!("row index {irow} is not positive"));
    }
    let row0 = usize::try_from(irow - 1).map_err(|_| format!("row index {irow} is invalid"))?;
    let last = row0.checked_add(nvals).ok_or_else(|| format!("row index {irow} overflows"))?;
    if last > h.nrows {
        let rows = if nvals == 1 { format!("row {irow} lies") } else { format!("rows {irow}..{last} lie") };
        return Err(format!(
            "{rows} beyond NROW={} (a dimension lie: {nvals} value(s) starting at row {irow})",
            h.nrows
        ));
    }
    let col0 = usize::try_from(icol - 1).map_err(|_| format!("column index {icol} is invalid"))?;
    Ok((col0, row0))
}

fn assemble(h: Header, acc: Acc, file: &Path, occurrence: usize) -> Op4Matrix {
    let storage = if acc.chunks.is_empty() && !acc.any_sparse && !acc.any_dense {
        Op4Storage::NoData
    } else if acc.any_sparse {
        if h.bigmat {
            Op4Storage::BigMat
        } else {
            Op4Storage::Sparse
        }
    } else {
        Op4Storage::Dense
    };
    let identity = storage == Op4Storage::NoData && h.form == 8;
    let data = if h.complex() {
        let mut m = if identity {
            DMatrix::<Complex<f64>>::identity(h.nrows, h.ncols)
        } else {
            DMatrix::from_element(h.nrows, h.ncols, Complex::new(0.0, 0.0))
        };
        for ch in &acc.chunks {
            for (k, pair) in ch.vals.chunks_exact(2).enumerate() {
                if let (Some(slot), [re, im]) = (m.get_mut((ch.row0 + k, ch.col)), pair) {
                    *slot = Complex::new(*re, *im);
                }
            }
        }
        Op4Data::Complex(m)
    } else {
        let mut m =
            if identity { DMatrix::<f64>::identity(h.nrows, h.ncols) } else { DMatrix::zeros(h.nrows, h.ncols) };
        for ch in &acc.chunks {
            for (k, v) in ch.vals.iter().enumerate() {
                if let Some(slot) = m.get_mut((ch.row0 + k, ch.col)) {
                    *slot = *v;
                }
            }
        }
        Op4Data::Real(m)
    };
    Op4Matrix {
        name: h.name,
        nrows: h.nrows,
        ncols: h.ncols,
        form: h.form,
        type_code: h.type_code,
        data,
        ordinal: h.ordinal,
        occurrence,
        storage,
        file: file.to_path_buf(),
    }
}

fn occurrence_of(done: &[Op4Matrix], name: &str) -> usize {
    done.iter().filter(|m| m.name.eq_ignore_ascii_case(name)).count() + 1
}

/// Validate the integer header fields shared by both encodings.
fn validate_header(
    ncols: i64,
    nrows_raw: i64,
    form: i64,
    type_code: i64,
    max_elements: usize,
) -> Result<(usize, usize, i32, i32, bool), String> {
    if !(1..=4).contains(&type_code) {
        return Err(format!(
            "unknown type code {type_code} (expected 1 = real single, 2 = real double, \
             3 = complex single, 4 = complex double)"
        ));
    }
    let ncols_u = usize::try_from(ncols).map_err(|_| format!("column count NCOL={ncols} is negative"))?;
    let nrows_u =
        usize::try_from(nrows_raw.unsigned_abs()).map_err(|_| format!("row count NROW={nrows_raw} is out of range"))?;
    let form_i = i32::try_from(form).map_err(|_| format!("form {form} is out of range"))?;
    if ncols_u > max_elements || nrows_u > max_elements {
        return Err(format!("declared size {nrows_u} x {ncols_u} exceeds the limit of {max_elements} elements"));
    }
    match nrows_u.checked_mul(ncols_u) {
        Some(n) if n <= max_elements => {}
        _ => return Err(format!("declared size {nrows_u} x {ncols_u} exceeds the limit of {max_elements} elements")),
    }
    let bigmat = nrows_raw < 0 || nrows_u > 65535;
    Ok((ncols_u, nrows_u, form_i, type_code as i32, bigmat))
}

// ---------------------------------------------------------------------------------------------
// Binary
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
struct BinFmt {
    big: bool,
    msize: usize,
    wsize: usize,
}

fn read_uint(bytes: &[u8], at: usize, size: usize, big: bool) -> Option<u64> {
    let s = bytes.get(at..at.checked_add(size)?)?;
    match size {
        4 => {
            let a: [u8; 4] = s.try_into().ok()?;
            Some(if big { u32::from_be_bytes(a) } else { u32::from_le_bytes(a) } as u64)
        }
        8 => {
            let a: [u8; 8] = s.try_into().ok()?;
            Some(if big { u64::from_be_bytes(a) } else { u64::from_le_bytes(a) })
        }
        _ => None,
    }
}

fn read_int(bytes: &[u8], at: usize, size: usize, big: bool) -> Option<i64> {
    let u = read_uint(bytes, at, size, big)?;
    Some(match size {
        4 => u as u32 as i32 as i64,
        _ => u as i64,
    })
}

/// Find byte order, marker size and word size from the first record (header: 24 or 48 bytes,
/// with matching trailing marker).
fn detect_binary(bytes: &[u8]) -> Option<BinFmt> {
    for msize in [4usize, 8] {
        for big in [false, true] {
            let Some(m) = read_uint(bytes, 0, msize, big) else {
                continue;
            };
            if m != 24 && m != 48 {
                continue;
            }
            let len = m as usize;
            if read_uint(bytes, msize + len, msize, big) == Some(m) {
                return Some(BinFmt { big, msize, wsize: if m == 24 { 4 } else { 8 } });
            }
        }
    }
    // A binary header whose record is cut short or whose trailing marker is damaged: still
    // binary (so the error says what is wrong with the record), as long as it is not text.
    if !looks_like_text(bytes) {
        for msize in [4usize, 8] {
            for big in [false, true] {
                if let Some(m @ (24 | 48)) = read_uint(bytes, 0, msize, big) {
                    return Some(BinFmt { big, msize, wsize: if m == 24 { 4 } else { 8 } });
                }
            }
        }
    }
    None
}

/// The first line (up to 200 bytes) is printable ASCII.
fn looks_like_text(bytes: &[u8]) -> bool {
    bytes.iter().take(200).take_while(|&&b| b != b'\n').all(|&b| (0x20..0x7f).contains(&b) || b == b'\t' || b == b'\r')
}

struct BinReader<'a> {
    bytes: &'a [u8],
    pos: usize,
    fmt: BinFmt,
    path: &'a Path,
    max_elements: usize,
}

/// Context of the matrix being read, to build errors.
struct Ctx<'a> {
    path: &'a Path,
    name: String,
    ordinal: usize,
}

impl Ctx<'_> {
    fn err(&self, record: String, location: Op4Location, reason: String) -> Op4Error {
        Op4Error::Matrix {
            path: self.path.to_path_buf(),
            name: if self.name.is_empty() { "?".into() } else { self.name.clone() },
            ordinal: self.ordinal,
            record,
            location,
            reason,
        }
    }
}

impl<'a> BinReader<'a> {
    fn new(bytes: &'a [u8], fmt: BinFmt, path: &'a Path, max_elements: usize) -> Self {
        BinReader { bytes, pos: 0, fmt, path, max_elements }
    }

    /// Read one Fortran record at `self.pos`; returns (offset of its leading marker, payload).
    fn record(&mut self) -> Result<(usize, &'a [u8]), String> {
        let at = self.pos;
        let m = self.fmt.msize;
        let total = self.bytes.len();
        let Some(len) = read_uint(self.bytes, at, m, self.fmt.big) else {
            return Err(format!("file ends inside the {m}-byte record marker (file has {total} bytes)"));
        };
        // A marker that only makes sense in the other byte order: say so (mixed endianness).
        let other_order =
            |at: usize, what: &str, fits: &dyn Fn(u64) -> bool| match read_uint(self.bytes, at, m, !self.fmt.big) {
                Some(s) if fits(s) => format!(
                    "; read {} it is {s}: {what} in the other byte order than the file's first \
                     header (mixed endianness)",
                    if self.fmt.big { "little-endian" } else { "big-endian" }
                ),
                _ => String::new(),
            };
        let len_us = usize::try_from(len).ok().filter(|&l| l <= total).ok_or_else(|| {
            let hint = other_order(at, "a record", &|s| s <= (total - at) as u64);
            format!("record length {len} is larger than the whole file ({total} bytes){hint}")
        })?;
        let start = at + m;
        let end = start + len_us;
        let Some(payload) = self.bytes.get(start..end) else {
            return Err(format!(
                "record of {len_us} bytes runs past the end of the file (file has {total} bytes, \
                 {} after the marker): truncated",
                total.saturating_sub(start)
            ));
        };
        match read_uint(self.bytes, end, m, self.fmt.big) {
            Some(t) if t == len => {}
            Some(t) => {
                let hint = other_order(end, "the trailing marker", &|s| s == len);
                return Err(format!(
                    "trailing record marker {t} at byte {end} does not match the leading marker \
                     {len}: wrong record length{hint}"
                ));
            }
            None => {
                return Err(format!(
                    "file ends before the trailing record marker at byte {end} (file has {total} \
                     bytes): truncated"
                ))
            }
        }
        self.pos = end + m;
        Ok((at, payload))
    }

    fn word(&self, payload: &[u8], i: usize) -> Option<i64> {
        read_int(payload, i.checked_mul(self.fmt.wsize)?, self.fmt.wsize, self.fmt.big)
    }

    fn read_all(mut self) -> Result<Vec<Op4Matrix>, Op4Error> {
        let mut out: Vec<Op4Matrix> = Vec::new();
        while self.pos < self.bytes.len() {
            let m = self.read_matrix(out.len() + 1, &out)?;
            out.push(m);
        }
        Ok(out)
    }

    fn read_matrix(&mut self, ordinal: usize, done: &[Op4Matrix]) -> Result<Op4Matrix, Op4Error> {
        let w = self.fmt.wsize;
        let hdr_at = self.pos;
        let mut ctx = Ctx { path: self.path, name: String::new(), ordinal };
        let hdr_rec = format!("header record at byte {hdr_at}");
        // Peek at the name for the error message even when the record is damaged.
        let name_at = hdr_at + self.fmt.msize + 4 * w;
        if let Some(nb) = self.bytes.get(name_at..name_at + 2 * w) {
            // Only a printable name: a damaged record shows `?`, not stray bytes.
            ctx.name = Some(decode_name(nb)).filter(|n| n.bytes().all(|b| b.is_ascii_graphic())).unwrap_or_default();
        }
        let (_, payload) = self.record().map_err(|r| ctx.err(hdr_rec.clone(), Op4Location::Byte(hdr_at), r))?;
        let expect = 6 * w;
        if payload.len() != expect {
            return Err(ctx.err(
                hdr_rec,
                Op4Location::Byte(hdr_at),
                format!(
                    "header record length {} is not {expect} (4 words and a {}-character name, \
                     as in the file's first header)",
                    payload.len(),
                    2 * w
                ),
            ));
        }
        let f = |i| self.word(payload, i).unwrap_or(0);
        let (ncols_raw, nrows_raw, form_raw, type_raw) = (f(0), f(1), f(2), f(3));
        ctx.name = decode_name(payload.get(4 * w..6 * w).unwrap_or(&[]));
        let (ncols, nrows, form, type_code, bigmat) =
            validate_header(ncols_raw, nrows_raw, form_raw, type_raw, self.max_elements)
                .map_err(|r| ctx.err(hdr_rec.clone(), Op4Location::Byte(hdr_at), r))?;
        let h = Header { name: ctx.name.clone(), ordinal, ncols, nrows, form, type_code, bigmat };
        // Words per value and bytes per real number.
        let (wpv, real_bytes) = match (w, type_code) {
            (4, 1) => (1, 4),
            (4, 2) => (2, 8),
            (4, 3) => (2, 4),
            (4, _) => (4, 8),
            (_, 1) | (_, 2) => (1, 8),
            _ => (2, 8),
        };
        let nums_per_value = if h.complex() { 2 } else { 1 };
        let mut acc = Acc::new();
        loop {
            let rec_at = self.pos;
            if rec_at >= self.bytes.len() {
                return Err(ctx.err(
                    format!("record at byte {rec_at}"),
                    Op4Location::Byte(rec_at),
                    format!(
                        "file ends inside the matrix: expected a column record or the \
                         end-of-matrix record (column {})",
                        ncols + 1
                    ),
                ));
            }
            // Name the record by its ICOL when that word is there, even if the record is bad.
            // (Not when the marker cannot be a record length here: the word is then garbage too.)
            let plausible = read_uint(self.bytes, rec_at, self.fmt.msize, self.fmt.big)
                .is_some_and(|l| l <= self.bytes.len() as u64);
            let icol_peek = read_int(self.bytes, rec_at + self.fmt.msize, w, self.fmt.big).filter(|_| plausible);
            let rec_name = match icol_peek {
                Some(c) if c == ncols as i64 + 1 => format!("end-of-matrix record at byte {rec_at}"),
                Some(c) => format!("column {c} record at byte {rec_at}"),
                None => format!("column record at byte {rec_at}"),
            };
            let (_, payload) = self.record().map_err(|r| ctx.err(rec_name.clone(), Op4Location::Byte(rec_at), r))?;
            let rerr = |reason: String| ctx.err(rec_name.clone(), Op4Location::Byte(rec_at), reason);
            if payload.len() < 3 * w {
                return Err(rerr(format!(
                    "record length {} is shorter than the 3-word column header ICOL, IROW, NW",
                    payload.len()
                )));
            }
            let (icol, irow, nw) = (
                self.word(payload, 0).unwrap_or(0),
                self.word(payload, 1).unwrap_or(0),
                self.word(payload, 2).unwrap_or(0),
            );
            if icol == ncols as i64 + 1 {
                // End of matrix: its dummy value is not checked (writers disagree on its NW).
                break;
            }
            let expected_len =
                u64::try_from(nw).ok().and_then(|n| n.checked_add(3)).and_then(|n| n.checked_mul(w as u64));
            if expected_len != Some(payload.len() as u64) {
                return Err(rerr(format!(
                    "record length {} does not match the column header (ICOL={icol}, IROW={irow}, \
                     NW={nw} words of {w} bytes: expected {} bytes)",
                    payload.len(),
                    expected_len.map_or("an impossible number of".to_string(), |l| l.to_string())
                )));
            }
            if icol < 1 || icol > ncols as i64 {
                return Err(rerr(format!(
                    "column index {icol} beyond NCOL={ncols} (valid columns are 1..={ncols}, \
                     the end-of-matrix record is column {})",
                    ncols + 1
                )));
            }
            let nw = nw as usize; // bounded by the record length checked above
            let data = payload.get(3 * w..).unwrap_or(&[]);
            if irow > 0 {
                acc.any_dense = true;
                if !nw.is_multiple_of(wpv) {
                    return Err(rerr(format!(
                        "NW={nw} words is not a whole number of {} values ({wpv} words each)",
                        type_name(type_code)
                    )));
                }
                let nvals = nw / wpv;
                let (col0, row0) = check_run(&h, icol, irow, nvals).map_err(&rerr)?;
                let vals = self.floats(data, nvals * nums_per_value, real_bytes);
                acc.chunks.push(Chunk { col: col0, row0, vals });
            } else if irow == 0 {
                acc.any_sparse = true;
                let hw = if bigmat { 2 } else { 1 };
                let mut i = 0usize; // word index in data
                let mut s = 0usize;
                while i < nw {
                    s += 1;
                    let off = rec_at + self.fmt.msize + (3 + i) * w;
                    let serr = |reason: String| {
                        ctx.err(
                            format!("column {icol} record at byte {rec_at}, string {s} at byte {off}"),
                            Op4Location::Byte(off),
                            reason,
                        )
                    };
                    if i + hw > nw {
                        return Err(serr(format!(
                            "string header needs {hw} word(s) but only {} remain of NW={nw}",
                            nw - i
                        )));
                    }
                    let a = self.word(data, i).unwrap_or(0);
                    let (l, srow) = if bigmat {
                        (a.saturating_sub(1), self.word(data, i + 1).unwrap_or(0))
                    } else {
                        if a <= 0 {
                            return Err(serr(format!(
                                "string header IS={a} is not positive (IS = IROW + 65536*(L+1))"
                            )));
                        }
                        let l1 = a / 65536;
                        (l1 - 1, a - 65536 * l1)
                    };
                    i += hw;
                    if l <= 0 || !(l as usize).is_multiple_of(wpv) {
                        return Err(serr(format!(
                            "string length L={l} words is not a positive whole number of {} \
                             values ({wpv} words each)",
                            type_name(type_code)
                        )));
                    }
                    let l = l as usize;
                    if l > nw - i {
                        return Err(serr(format!(
                            "string of L={l} words overruns the column: only {} of NW={nw} remain",
                            nw - i
                        )));
                    }
                    let nvals = l / wpv;
                    let (col0, row0) = check_run(&h, icol, srow, nvals).map_err(&serr)?;
                    let sdata = data.get(i * w..(i + l) * w).unwrap_or(&[]);
                    let vals = self.floats(sdata, nvals * nums_per_value, real_bytes);
                    acc.chunks.push(Chunk { col: col0, row0, vals });
                    i += l;
                }
            } else {
                return Err(rerr(format!("row index IROW={irow} is negative")));
            }
        }
        Ok(assemble(h, acc, self.path, occurrence_of(done, &ctx.name)))
    }

    fn floats(&self, data: &[u8], n: usize, real_bytes: usize) -> Vec<f64> {
        let big = self.fmt.big;
        data.chunks_exact(real_bytes)
            .take(n)
            .map(|c| match real_bytes {
                4 => {
                    let a: [u8; 4] = c.try_into().unwrap_or([0; 4]);
                    f64::from(if big { f32::from_be_bytes(a) } else { f32::from_le_bytes(a) })
                }
                _ => {
                    let a: [u8; 8] = c.try_into().unwrap_or([0; 8]);
                    if big {
                        f64::from_be_bytes(a)
                    } else {
                        f64::from_le_bytes(a)
                    }
                }
            })
            .collect()
    }
}

fn decode_name(bytes: &[u8]) -> String {
    let s = String::from_utf8_lossy(bytes);
    s.trim_matches(|c: char| c == ' ' || c == '\0').to_string()
}

// ---------------------------------------------------------------------------------------------
// ASCII
// ---------------------------------------------------------------------------------------------

struct AsciiReader<'a> {
    lines: Vec<&'a [u8]>,
    /// Index of the next line to read (0-based; line number is idx + 1).
    idx: usize,
    path: &'a Path,
    max_elements: usize,
}

/// Number field layout from the header format (`1P,3E23.16` → 3 per line, 23 wide).
#[derive(Clone, Copy)]
struct NumFmt {
    per_line: usize,
    width: usize,
}

fn trim_bytes(s: &[u8]) -> &[u8] {
    let start = s.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(s.len());
    let end = s.iter().rposition(|b| !b.is_ascii_whitespace()).map_or(start, |p| p + 1);
    s.get(start..end).unwrap_or(&[])
}

fn text(s: &[u8]) -> String {
    String::from_utf8_lossy(s).into_owned()
}

/// Parse an integer field (surrounding blanks allowed).
fn parse_int(s: &[u8]) -> Option<i64> {
    std::str::from_utf8(trim_bytes(s)).ok()?.parse().ok()
}

/// Integers of a record line: whitespace-separated, or failing that fixed 8-wide fields.
fn parse_ints(line: &[u8], n: usize) -> Option<Vec<i64>> {
    let toks: Vec<&[u8]> = line.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty()).collect();
    if toks.len() == n {
        if let Some(v) = toks.iter().map(|t| parse_int(t)).collect::<Option<Vec<_>>>() {
            return Some(v);
        }
    }
    let body = trim_end(line);
    if body.len() > 8 * n {
        return None;
    }
    (0..n).map(|k| parse_int(body.get(8 * k..(8 * k + 8).min(body.len()))?)).collect()
}

fn trim_end(s: &[u8]) -> &[u8] {
    let end = s.iter().rposition(|b| !b.is_ascii_whitespace()).map_or(0, |p| p + 1);
    s.get(..end).unwrap_or(&[])
}

/// A line of numbers, not a header or an integer record (whose first 8 columns hold an integer).
fn is_value_line(line: &[u8]) -> bool {
    !trim_bytes(line).is_empty() && parse_int(line.get(..8.min(line.len())).unwrap_or(&[])).is_none()
}

/// Parse one fixed-width Fortran real field.
fn parse_real(field: &[u8]) -> Option<f64> {
    let t = std::str::from_utf8(trim_bytes(field)).ok()?;
    if t.is_empty() {
        return None;
    }
    let lower = t.to_ascii_lowercase();
    let unsigned = lower.trim_start_matches(['+', '-']);
    if unsigned == "nan" || unsigned == "inf" || unsigned == "infinity" {
        return lower.parse().ok();
    }
    if !t.contains('.') {
        return None; // Fortran E format always has a decimal point: an integer here is misplaced
    }
    let mut s: String = t.replace(['D', 'd'], "E");
    if !s.contains(['E', 'e']) {
        // Fortran drops the exponent letter for three-digit exponents: 1.0000+100.
        let bytes = s.as_bytes();
        let p = (1..bytes.len()).rev().find(|&i| {
            matches!(bytes.get(i), Some(b'+' | b'-'))
                && bytes.get(i - 1).is_some_and(|b| b.is_ascii_digit() || *b == b'.')
        });
        if let Some(p) = p {
            s.insert(p, 'E');
        }
    }
    s.parse().ok()
}

impl<'a> AsciiReader<'a> {
    fn new(bytes: &'a [u8], path: &'a Path, max_elements: usize) -> Self {
        let mut lines: Vec<&[u8]> = bytes.split(|&b| b == b'\n').collect();
        if lines.last().is_some_and(|l| l.is_empty()) {
            lines.pop();
        }
        let lines = lines.into_iter().map(|l| l.strip_suffix(b"\r").unwrap_or(l)).collect();
        AsciiReader { lines, idx: 0, path, max_elements }
    }

    fn read_all(mut self) -> Result<Vec<Op4Matrix>, Op4Error> {
        let mut out: Vec<Op4Matrix> = Vec::new();
        loop {
            while self.lines.get(self.idx).is_some_and(|l| trim_bytes(l).is_empty()) {
                self.idx += 1;
            }
            if self.idx >= self.lines.len() {
                return Ok(out);
            }
            let m = self.read_matrix(out.len() + 1, &out)?;
            out.push(m);
        }
    }

    /// Next line and its 1-based number.
    fn next_line(&mut self) -> Option<(usize, &'a [u8])> {
        let l = *self.lines.get(self.idx)?;
        self.idx += 1;
        Some((self.idx, l))
    }

    fn read_matrix(&mut self, ordinal: usize, done: &[Op4Matrix]) -> Result<Op4Matrix, Op4Error> {
        let (hl, line) = match self.next_line() {
            Some(x) => x,
            None => {
                return Err(Op4Error::File { path: self.path.to_path_buf(), reason: "unexpected end of file".into() })
            }
        };
        let mut ctx = Ctx { path: self.path, name: String::new(), ordinal };
        let hrec = format!("line {hl} (header)");
        let herr = |ctx: &Ctx, reason: String| ctx.err(hrec.clone(), Op4Location::Line(hl), reason);
        if let Some(bad) = line.iter().position(|b| !(0x20..0x7f).contains(b) && *b != b'\t') {
            ctx.name = text(trim_bytes(line.get(32..40.min(line.len())).unwrap_or(&[])));
            return Err(herr(
                &ctx,
                format!(
                    "non-ASCII byte 0x{:02x} at column {} of the header line",
                    line.get(bad).copied().unwrap_or(0),
                    bad + 1
                ),
            ));
        }
        // Name and number format: the name is in columns 33-40, the format follows ("1P,...").
        let rest = line.get(32..).unwrap_or(&[]);
        let rest_s = text(rest);
        let (name, fmt_str) = match rest_s.to_ascii_uppercase().find("1P,") {
            Some(p) => {
                (rest_s.get(..p).unwrap_or("").trim().to_string(), rest_s.get(p + 3..).unwrap_or("").trim().to_string())
            }
            None => {
                let n = rest_s.get(..8.min(rest_s.len())).unwrap_or("").trim().to_string();
                (n, rest_s.get(8.min(rest_s.len())..).unwrap_or("").trim().to_string())
            }
        };
        ctx.name = name;
        let numfmt = if fmt_str.is_empty() {
            NumFmt { per_line: 5, width: 16 }
        } else {
            parse_numfmt(&fmt_str).ok_or_else(|| {
                herr(&ctx, format!("number format {fmt_str:?} is not of the form nEw.d (e.g. 1P,3E23.16)"))
            })?
        };
        let names = ["NCOL", "NROW", "NF (form)", "NTYPE (type)"];
        let mut vals = [0i64; 4];
        for (k, v) in vals.iter_mut().enumerate() {
            let field = line.get(8 * k..(8 * k + 8).min(line.len())).unwrap_or(&[]);
            *v = parse_int(field).ok_or_else(|| {
                herr(
                    &ctx,
                    format!(
                        "{} field {:?} (columns {}-{}) is not an integer",
                        names.get(k).copied().unwrap_or("?"),
                        text(field),
                        8 * k + 1,
                        8 * k + 8
                    ),
                )
            })?;
        }
        let (ncols, nrows, form, type_code, bigmat) =
            validate_header(vals[0], vals[1], vals[2], vals[3], self.max_elements).map_err(|r| herr(&ctx, r))?;
        let h = Header { name: ctx.name.clone(), ordinal, ncols, nrows, form, type_code, bigmat };
        let nums_per_value = if h.complex() { 2 } else { 1 };
        // Sparse L counts 4-byte words: a double is 2 words, one number.
        let wper: usize = if type_code % 2 == 1 { 1 } else { 2 };
        let mut acc = Acc::new();
        loop {
            let Some((cl, cline)) = self.next_line() else {
                return Err(ctx.err(
                    format!("line {} (end of file)", self.lines.len() + 1),
                    Op4Location::Line(self.lines.len() + 1),
                    format!(
                        "file ends inside the matrix: expected a column record or the \
                         end-of-matrix record (column {}): truncated",
                        ncols + 1
                    ),
                ));
            };
            let cerr = |rec: &str, reason: String| ctx.err(format!("line {cl} ({rec})"), Op4Location::Line(cl), reason);
            let Some(ints) = parse_ints(cline, 3) else {
                return Err(cerr(
                    "column record",
                    format!(
                        "expected a column record of three integers ICOL IROW NW, found {:?}",
                        text(trim_bytes(cline))
                    ),
                ));
            };
            let (icol, irow, nw) = (
                ints.first().copied().unwrap_or(0),
                ints.get(1).copied().unwrap_or(0),
                ints.get(2).copied().unwrap_or(0),
            );
            let crec = if icol == ncols as i64 + 1 {
                "end-of-matrix record".to_string()
            } else {
                format!("column {icol} record")
            };
            if nw < 0 {
                return Err(cerr(&crec, format!("word count NW={nw} is negative")));
            }
            let nw = usize::try_from(nw).unwrap_or(usize::MAX);
            if icol == ncols as i64 + 1 {
                // The dummy value(s) of the end-of-matrix record are skipped, not parsed: MSC
                // NASTRAN writes them in the format of another matrix (an E22.15 value closing a
                // 1P,3E23.16 matrix). Only lines that are not integer records are skipped.
                let mut lines = nw.div_ceil(numfmt.per_line.max(1));
                while lines > 0 && self.lines.get(self.idx).is_some_and(|l| is_value_line(l)) {
                    self.idx += 1;
                    lines -= 1;
                }
                break;
            }
            if icol < 1 || icol > ncols as i64 {
                return Err(cerr(
                    &crec,
                    format!(
                        "column index {icol} beyond NCOL={ncols} (valid columns are 1..={ncols}, \
                         the end-of-matrix record is column {})",
                        ncols + 1
                    ),
                ));
            }
            if irow > 0 {
                acc.any_dense = true;
                if nw % nums_per_value != 0 {
                    return Err(cerr(&crec, format!("NW={nw} numbers is odd for a complex matrix (re, im pairs)")));
                }
                let nvals = nw / nums_per_value;
                let (col0, row0) = check_run(&h, icol, irow, nvals).map_err(|r| cerr(&crec, r))?;
                let vals = self.read_numbers(&ctx, nw, numfmt, &format!("column {icol} data"))?;
                acc.chunks.push(Chunk { col: col0, row0, vals });
            } else if irow == 0 {
                acc.any_sparse = true;
                let hw = if bigmat { 2 } else { 1 };
                let mut left = nw;
                while left > 0 {
                    let Some((sl, sline)) = self.next_line() else {
                        return Err(ctx.err(
                            format!("line {} (column {icol} string header)", self.lines.len() + 1),
                            Op4Location::Line(self.lines.len() + 1),
                            format!(
                                "file ends inside column {icol}: {left} of NW={nw} words still \
                                 expected: truncated"
                            ),
                        ));
                    };
                    let serr = |reason: String| {
                        ctx.err(format!("line {sl} (column {icol} string header)"), Op4Location::Line(sl), reason)
                    };
                    let ntok = sline.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty()).count();
                    let ints = parse_ints(sline, hw).ok_or_else(|| {
                        let hint = if ntok == 3 - hw {
                            if bigmat {
                                " (a one-word header IS belongs to a non-BIGMAT matrix, whose \
                                 NROW is positive)"
                            } else {
                                " (a two-word header L+1 IROW belongs to a BIGMAT matrix, whose \
                                 NROW is negative)"
                            }
                        } else {
                            ""
                        };
                        serr(format!(
                            "expected a {} string header, found {:?}{hint}",
                            if bigmat { "BIGMAT two-integer (L+1 IROW)" } else { "one-integer (IS)" },
                            text(trim_bytes(sline))
                        ))
                    })?;
                    let a = ints.first().copied().unwrap_or(0);
                    let (l, srow) = if bigmat {
                        (a.saturating_sub(1), ints.get(1).copied().unwrap_or(0))
                    } else {
                        if a <= 0 {
                            return Err(serr(format!(
                                "string header IS={a} is not positive (IS = IROW + 65536*(L+1))"
                            )));
                        }
                        let l1 = a / 65536;
                        (l1 - 1, a - 65536 * l1)
                    };
                    if left < hw {
                        return Err(serr(format!(
                            "string header needs {hw} word(s) but only {left} remain of NW={nw}"
                        )));
                    }
                    left -= hw;
                    let wpv = wper * nums_per_value;
                    if l <= 0 || !(l as usize).is_multiple_of(wpv) {
                        return Err(serr(format!(
                            "string length L={l} words is not a positive whole number of {} \
                             values ({wpv} words each)",
                            type_name(type_code)
                        )));
                    }
                    let l = l as usize;
                    if l > left {
                        return Err(serr(format!(
                            "string of L={l} words overruns the column: only {left} of NW={nw} \
                             remain"
                        )));
                    }
                    left -= l;
                    let nvals = l / wpv;
                    let (col0, row0) = check_run(&h, icol, srow, nvals).map_err(&serr)?;
                    let vals =
                        self.read_numbers(&ctx, nvals * nums_per_value, numfmt, &format!("column {icol} data"))?;
                    acc.chunks.push(Chunk { col: col0, row0, vals });
                }
            } else {
                return Err(cerr(&crec, format!("row index IROW={irow} is negative")));
            }
        }
        Ok(assemble(h, acc, self.path, occurrence_of(done, &ctx.name)))
    }

    /// Read `n` numbers of fixed width from the following lines.
    fn read_numbers(&mut self, ctx: &Ctx, n: usize, fmt: NumFmt, what: &str) -> Result<Vec<f64>, Op4Error> {
        let mut out = Vec::new();
        let w = fmt.width;
        while out.len() < n {
            let Some((ln, line)) = self.next_line() else {
                let ln = self.lines.len() + 1;
                return Err(ctx.err(
                    format!("line {ln} ({what})"),
                    Op4Location::Line(ln),
                    format!("file ends after {} of {n} numbers: truncated", out.len()),
                ));
            };
            let lerr = |reason: String| ctx.err(format!("line {ln} ({what})"), Op4Location::Line(ln), reason);
            let body = trim_end(line);
            if body.is_empty() {
                return Err(lerr(format!("blank line where {} more numbers were expected", n - out.len())));
            }
            let nf = body.len().div_ceil(w);
            let take = nf.min(n - out.len());
            for k in 0..take {
                // Fields are right-aligned, so a complete field is always `w` characters wide.
                let Some(field) = body.get(k * w..(k + 1) * w) else {
                    return Err(lerr(format!(
                        "field {} (columns {}-{}) is cut short: the line ends at column {} (truncated line, \
                         or a format that does not match the data)",
                        k + 1,
                        k * w + 1,
                        (k + 1) * w,
                        body.len()
                    )));
                };
                let v = parse_real(field).ok_or_else(|| {
                    let hint = if parse_int(field).is_some() {
                        " (an integer where data was expected: a string header or record came \
                         early, so a count before it - NW, or a string length L - is too large)"
                    } else {
                        ""
                    };
                    lerr(format!(
                        "field {} (columns {}-{}) {:?} is not a number of the header's format (width {w}){hint}",
                        k + 1,
                        k * w + 1,
                        (k + 1) * w,
                        text(field)
                    ))
                })?;
                out.push(v);
            }
            if let Some(extra) = body.get(take * w..) {
                if !trim_bytes(extra).is_empty() {
                    return Err(lerr(format!(
                        "unexpected characters {:?} after the {take} number(s) this record \
                         still needed (field width {w}; does the header format match the data?)",
                        text(trim_bytes(extra))
                    )));
                }
            }
        }
        Ok(out)
    }
}

/// Parse `3E23.16` / `5D16.9` (after the `1P,` prefix) into the field width.
fn parse_numfmt(s: &str) -> Option<NumFmt> {
    let s = s.trim().to_ascii_uppercase();
    let s = s.strip_prefix("1P,").unwrap_or(&s);
    let p = s.find(['E', 'D'])?;
    let count: usize = s.get(..p)?.trim().parse().ok()?;
    let after = s.get(p + 1..)?;
    let wtxt = after.split('.').next()?;
    let width: usize = wtxt.trim().parse().ok()?;
    if count == 0 || width == 0 || width > 200 {
        return None;
    }
    Some(NumFmt { per_line: count, width })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_real_forms() {
        assert_eq!(parse_real(b" 1.0000000000000000E+03"), Some(1000.0));
        assert_eq!(parse_real(b"-7.207785778E-04"), Some(-7.207785778e-4));
        assert_eq!(parse_real(b" 1.5D+02"), Some(150.0));
        assert_eq!(parse_real(b" 1.0000000000000000+100"), Some(1e100));
        assert_eq!(parse_real(b"-2.5-100"), Some(-2.5e-100));
        assert!(parse_real(b"     NaN").is_some_and(f64::is_nan));
        assert_eq!(parse_real(b"  458755"), None);
        assert_eq!(parse_real(b"   "), None);
    }

    #[test]
    fn numfmt() {
        assert_eq!(parse_numfmt("3E23.16").map(|f| f.width), Some(23));
        assert_eq!(parse_numfmt("1P,5E16.9").map(|f| f.width), Some(16));
        assert!(parse_numfmt("xyz").is_none());
    }

    #[test]
    fn concatenated_ascii_numbers() {
        let src = b"       2       1       2       4QHH     1P,5E16.9\n       1       1       2\n-7.207785778E-04-2.555991306E-05\n       3       1       1\n 1.000000000E+00\n";
        let f = Op4File::from_bytes(src, Path::new("t.op4")).expect("parse");
        let m = f.get("QHH").expect("QHH");
        let c = m.to_complex();
        assert_eq!(c[(0, 0)], Complex::new(-7.207785778e-4, -2.555991306e-5));
        assert_eq!(c[(0, 1)], Complex::new(0.0, 0.0));
    }
}

// ---------------------------------------------------------------------------------------------
// ASCII writer
// ---------------------------------------------------------------------------------------------

/// One number in NASTRAN's `1P,E23.16` field: ` d.dddddddddddddddE±xx`, 23 characters; a
/// three-digit exponent drops the `E` (`1.0000000000000000-300`), as Fortran writes it.
fn e23_16(x: f64) -> String {
    let s = format!("{:.16E}", x);
    let (mant, exp) = s.split_once('E').unwrap_or((&s, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let field = if exp.abs() >= 100 { format!("{mant}{exp:+04}") } else { format!("{mant}E{exp:+03}") };
    format!("{field:>23}")
}

/// Append one matrix to `out` as ASCII OP4 in NASTRAN's `1P,3E23.16` layout: the header
/// `%8d%8d%8d%8d%-8s1P,3E23.16` (NCOL, NROW, form, type 2 = real double or 4 = complex double,
/// name), then one dense column record `ICOL IROW NW` per column with a non-zero entry (from its
/// first to its last non-zero row; NW counts the numbers written, re and im separately), three
/// numbers per line, and the end-of-matrix record `NCOL+1 1 1` with a dummy value. Readable by
/// [`Op4File`] and pyNastran. The name must be 1–8 ASCII characters without blanks; values must
/// be finite.
pub fn write_ascii(out: &mut dyn std::io::Write, name: &str, form: i32, data: &Op4Data) -> std::io::Result<()> {
    use std::io::{Error, ErrorKind};
    if name.is_empty() || name.len() > 8 || !name.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("OP4 matrix name {name:?}: must be 1 to 8 ASCII characters without blanks"),
        ));
    }
    let (nrows, ncols, type_code) = match data {
        Op4Data::Real(m) => (m.nrows(), m.ncols(), 2),
        Op4Data::Complex(m) => (m.nrows(), m.ncols(), 4),
    };
    let finite = match data {
        Op4Data::Real(m) => m.iter().all(|v| v.is_finite()),
        Op4Data::Complex(m) => m.iter().all(|z| z.re.is_finite() && z.im.is_finite()),
    };
    if !finite {
        return Err(Error::new(ErrorKind::InvalidInput, format!("OP4 matrix {name}: non-finite entry")));
    }
    let mut text = String::new();
    text.push_str(&format!("{ncols:8}{nrows:8}{form:8}{type_code:8}{name:<8}1P,3E23.16\n"));
    for j in 0..ncols {
        let nz = |i: usize| match data {
            Op4Data::Real(m) => m[(i, j)] != 0.0,
            Op4Data::Complex(m) => m[(i, j)] != Complex::new(0.0, 0.0),
        };
        let Some(first) = (0..nrows).find(|&i| nz(i)) else { continue };
        let last = (0..nrows).rev().find(|&i| nz(i)).unwrap_or(first);
        let mut nums = Vec::with_capacity((last - first + 1) * 2);
        for i in first..=last {
            match data {
                Op4Data::Real(m) => nums.push(m[(i, j)]),
                Op4Data::Complex(m) => {
                    nums.push(m[(i, j)].re);
                    nums.push(m[(i, j)].im);
                }
            }
        }
        text.push_str(&format!("{:8}{:8}{:8}\n", j + 1, first + 1, nums.len()));
        for line in nums.chunks(3) {
            for v in line {
                text.push_str(&e23_16(*v));
            }
            text.push('\n');
        }
    }
    text.push_str(&format!("{:8}{:8}{:8}\n{}\n", ncols + 1, 1, 1, e23_16(1.0)));
    out.write_all(text.as_bytes())
}

#[cfg(test)]
mod write_tests {
    use super::*;

    #[test]
    fn ascii_round_trip() {
        let c = DMatrix::from_fn(5, 4, |i, j| {
            if (i + j) % 3 == 0 {
                Complex::new(0.0, 0.0)
            } else {
                Complex::new((i as f64 - 2.0) * 1.234567890123456e-3 * (j + 1) as f64, 7.5e120 / (i + j + 1) as f64)
            }
        });
        let mut r = DMatrix::from_fn(3, 3, |i, j| (i as f64 + 0.1) * 10f64.powi(j as i32 * 150 - 150) - 1.0 / 3.0);
        r[(1, 1)] = 0.0;
        let zero = DMatrix::<f64>::zeros(2, 2);
        let mut buf = Vec::new();
        write_ascii(&mut buf, "QHH01", 2, &Op4Data::Complex(c.clone())).expect("write");
        write_ascii(&mut buf, "GL", 1, &Op4Data::Real(r.clone())).expect("write");
        write_ascii(&mut buf, "Z", 1, &Op4Data::Real(zero.clone())).expect("write");
        let text = String::from_utf8(buf.clone()).expect("ascii");
        assert!(text.starts_with("       4       5       2       4QHH01   1P,3E23.16\n"), "{text}");
        let f = Op4File::from_bytes(&buf, Path::new("rt.op4")).expect("read back");
        assert_eq!(f.matrices.len(), 3);
        let m = f.get("QHH01").expect("QHH01");
        assert_eq!((m.form, m.type_code), (2, 4));
        assert_eq!(m.to_complex(), c, "complex values are bit-identical");
        let g = f.get("GL").expect("GL");
        assert_eq!(g.to_real().expect("real"), r, "real values (incl. 3-digit exponents) are bit-identical");
        assert_eq!(f.get("Z").expect("Z").to_real().expect("real"), zero);
        assert!(write_ascii(&mut Vec::new(), "TOO_LONG_NAME", 1, &Op4Data::Real(zero.clone())).is_err());
        let mut bad = zero;
        bad[(0, 0)] = f64::NAN;
        assert!(write_ascii(&mut Vec::new(), "X", 1, &Op4Data::Real(bad)).is_err());
    }

    // The inputs are written with all 17 significant digits on purpose: the field must show
    // exactly those digits.
    #[allow(clippy::excessive_precision)]
    #[test]
    fn field_format_matches_nastran() {
        assert_eq!(e23_16(-68.425573679893645), "-6.8425573679893645E+01");
        assert_eq!(e23_16(4.4408920985006262e-16), " 4.4408920985006262E-16");
        assert_eq!(e23_16(0.0), " 0.0000000000000000E+00");
        assert_eq!(e23_16(1e-300), " 1.0000000000000000-300");
    }
}
