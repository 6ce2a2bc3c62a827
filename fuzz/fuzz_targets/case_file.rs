//! case.toml text → the parser → typed run settings. Errors are expected;
//! a panic is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(case) = archmesh::case::parse_case(text) else { return };
    let image = case.image.clone().unwrap_or_else(|| "drawing.png".into());
    let _ = archmesh::settings::resolve(
        case,
        Some(std::path::PathBuf::from("cases/x")),
        image,
        std::ffi::OsStr::new("x"),
        Default::default(),
    );
});
