//! OP4 reader: `Op4File::from_bytes_with_limit` on arbitrary bytes (ASCII or binary, detected
//! from the content), then every accessor on each matrix that parsed.
//!
//! Beyond "never panics", it checks what src/io/op4.rs documents:
//! * the element limit holds, and data dimensions equal the header's NROW x NCOL;
//! * `is_complex` follows the type code; a form 8 matrix without data is the identity;
//! * `to_real` succeeds exactly when every imaginary part is zero (then it equals the real
//!   parts), otherwise it names the first non-zero imaginary part in column-major order;
//! * `to_complex` has the same numbers;
//! * `get("NAME#k")` with the matrix's own name and occurrence finds it again;
//! * a larger element limit accepts the same file and reads the same numbers.
#![no_main]

use std::path::Path;

use aeroplant::io::op4::{Op4Data, Op4Error, Op4File, Op4Matrix, Op4Storage};
use libfuzzer_sys::fuzz_target;

/// Small on purpose: a 64x64 matrix at most, so no time goes into giant allocations.
const MAX_ELEMENTS: usize = 4096;

fuzz_target!(|data: &[u8]| {
    let label = Path::new("fuzz.op4");
    let result = Op4File::from_bytes_with_limit(data, label, MAX_ELEMENTS);
    if show() {
        match &result {
            Ok(f) => eprintln!("Ok: {}", f.holdings()),
            Err(e) => eprintln!("Err: {e}"),
        }
    }
    let Ok(file) = result else {
        return;
    };
    assert!(!file.matrices.is_empty(), "Ok with no matrix");
    let _ = file.holdings();
    for (i, m) in file.matrices.iter().enumerate() {
        check_matrix(&file, i, m);
    }
    // The limit only refuses; it never changes what is read.
    let big = Op4File::from_bytes_with_limit(data, label, MAX_ELEMENTS * 16)
        .unwrap_or_else(|e| panic!("accepted with limit {MAX_ELEMENTS}, refused with a larger one: {e}"));
    assert_eq!(big.matrices.len(), file.matrices.len());
    for (a, b) in file.matrices.iter().zip(&big.matrices) {
        assert!(same_data(&a.data, &b.data) && a.name == b.name && a.storage == b.storage);
    }
});

fn check_matrix(file: &Op4File, i: usize, m: &Op4Matrix) {
    assert_eq!(m.ordinal, i + 1, "ordinal");
    assert!(m.nrows.checked_mul(m.ncols).is_some_and(|n| n <= MAX_ELEMENTS), "{}", m.describe());
    assert!((1..=4).contains(&m.type_code), "type code {}", m.type_code);
    assert_eq!(m.is_complex(), m.type_code >= 3, "is_complex vs type {}", m.type_code);
    let _ = m.describe();
    let (r, c) = match &m.data {
        Op4Data::Real(a) => a.shape(),
        Op4Data::Complex(a) => a.shape(),
    };
    assert_eq!((r, c), (m.nrows, m.ncols), "data shape vs header");
    if m.storage == Op4Storage::NoData && m.form == 8 {
        let z = m.to_complex();
        for col in 0..m.ncols {
            for row in 0..m.nrows {
                let want = if row == col { 1.0 } else { 0.0 };
                assert!(z[(row, col)].re == want && z[(row, col)].im == 0.0, "form 8 without data is not I");
            }
        }
    }

    let z = m.to_complex();
    assert_eq!(z.shape(), (m.nrows, m.ncols));
    match (&m.data, m.to_real()) {
        (Op4Data::Real(a), Ok(re)) => {
            assert!(bits_eq(a.iter().copied(), re.iter().copied()), "to_real changed a real matrix");
            assert!(bits_eq(a.iter().copied(), z.iter().map(|v| v.re)), "to_complex re");
            assert!(z.iter().all(|v| v.im == 0.0), "to_complex im of a real matrix");
        }
        (Op4Data::Real(_), Err(e)) => panic!("to_real of a real matrix failed: {e}"),
        (Op4Data::Complex(a), Ok(re)) => {
            assert!(a.iter().all(|v| v.im == 0.0), "to_real accepted a non-zero imaginary part");
            assert!(bits_eq(a.iter().map(|v| v.re), re.iter().copied()), "to_real re");
            assert!(bits_eq(a.iter().map(|v| v.im), z.iter().map(|v| v.im)), "to_complex");
        }
        (Op4Data::Complex(a), Err(Op4Error::NotReal { row, col, imag, ordinal, .. })) => {
            assert_eq!(ordinal, m.ordinal);
            // nalgebra iterates column-major, like the check.
            let first = a.iter().position(|v| v.im != 0.0).expect("NotReal without a non-zero imaginary part");
            assert_eq!((row - 1, col - 1), (first % m.nrows, first / m.nrows), "NotReal position");
            assert_eq!(imag.to_bits(), a[(row - 1, col - 1)].im.to_bits(), "NotReal value");
        }
        (Op4Data::Complex(_), Err(e)) => panic!("to_real failed with another error: {e}"),
    }

    // Selecting the matrix by its own name and occurrence finds it (selectors are trimmed, so
    // only for names without surrounding whitespace).
    if m.name.trim() == m.name {
        let sel = format!("{}#{}", m.name, m.occurrence);
        let got = file.get(&sel).unwrap_or_else(|e| panic!("get({sel:?}) failed: {e}"));
        assert_eq!(got.ordinal, m.ordinal, "get({sel:?}) found another matrix");
    }
}

/// `FUZZ_SHOW=1` in the environment: print each input's outcome to stderr.
fn show() -> bool {
    static SHOW: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *SHOW.get_or_init(|| std::env::var_os("FUZZ_SHOW").is_some())
}

fn bits_eq(a: impl Iterator<Item = f64>, b: impl Iterator<Item = f64>) -> bool {
    a.map(f64::to_bits).eq(b.map(f64::to_bits))
}

fn same_data(a: &Op4Data, b: &Op4Data) -> bool {
    match (a, b) {
        (Op4Data::Real(a), Op4Data::Real(b)) => a.shape() == b.shape() && bits_eq(a.iter().copied(), b.iter().copied()),
        (Op4Data::Complex(a), Op4Data::Complex(b)) => {
            a.shape() == b.shape()
                && bits_eq(a.iter().map(|v| v.re), b.iter().map(|v| v.re))
                && bits_eq(a.iter().map(|v| v.im), b.iter().map(|v| v.im))
        }
        _ => false,
    }
}
