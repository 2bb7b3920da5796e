//! The TOML scene parser and checks: any input gives a scene or an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(source) = std::str::from_utf8(data) {
        let _ = radiosity::scene::parse_toml(source, None);
    }
});
