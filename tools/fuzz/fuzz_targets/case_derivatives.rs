//! Case loader, derivatives side: the input is `derivatives.toml`, next to the fixed, valid
//! Navion manifest (derivatives-only, three control surfaces), validated by
//! `aeroplant::io::case::parse_case` (the file-system-free core of `load_case`).
#![no_main]

use std::path::Path;

use aeroplant::io::case::parse_case;
use libfuzzer_sys::fuzz_target;

mod case_common;

const NAVION_MANIFEST: &str = include_str!("../../../tests/fixtures/cases/navion/manifest.toml");

fuzz_target!(|data: &[u8]| {
    let Ok(derivatives) = std::str::from_utf8(data) else {
        return;
    };
    let result = parse_case(Path::new("/fuzz/case"), NAVION_MANIFEST, Some(derivatives));
    if case_common::show() {
        match &result {
            Ok(c) => {
                eprintln!("Ok: {} control derivative sets", c.derivatives.as_ref().map_or(0, |d| d.controls.len()))
            }
            Err(e) => eprintln!("Err: {e}"),
        }
    }
    match result {
        Ok(case) => {
            case_common::check_case(&case);
            assert_eq!(case.derivatives.as_ref().map(|d| d.controls.len()), Some(3));
        }
        Err(e) => case_common::check_error(&e),
    }
});
