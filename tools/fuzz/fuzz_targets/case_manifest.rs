//! Case loader, manifest side: the input is `manifest.toml`, validated by
//! `aeroplant::io::case::parse_case` (the file-system-free core of `load_case`: same checks,
//! same errors) twice: with the Navion `derivatives.toml` present, and without a derivatives
//! file. The `[structure]` / `[aero]` OP4 files a manifest names are not read.
#![no_main]

use std::path::Path;

use aeroplant::io::case::parse_case;
use libfuzzer_sys::fuzz_target;

mod case_common;

const NAVION_DERIVATIVES: &str = include_str!("../../../tests/fixtures/cases/navion/derivatives.toml");

fuzz_target!(|data: &[u8]| {
    // load_case reads the manifest with read_to_string: non-UTF-8 never gets further.
    let Ok(manifest) = std::str::from_utf8(data) else {
        return;
    };
    let dir = Path::new("/fuzz/case");
    for derivatives in [Some(NAVION_DERIVATIVES), None] {
        let result = parse_case(dir, manifest, derivatives);
        if case_common::show() {
            let with = if derivatives.is_some() { "with" } else { "without" };
            match &result {
                Ok(c) => eprintln!("{with} derivatives: Ok: case {:?}, {} modes", c.name, c.modes.len()),
                Err(e) => eprintln!("{with} derivatives: Err: {e}"),
            }
        }
        match result {
            Ok(case) => case_common::check_case(&case),
            Err(e) => case_common::check_error(&e),
        }
    }
});
