//! The OBJ importer (without MTL files): any input gives pieces or an error, never a panic, and
//! whatever it imports passes the scene checks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use radiosity::import::{self, ImportOptions, Limits};

fuzz_target!(|data: &[u8]| {
    let options = ImportOptions {
        limits: Limits {
            max_vertices: 100_000,
            max_faces: 100_000,
            ..Limits::default()
        },
        ..ImportOptions::default()
    };
    if let Ok(imported) = import::obj::from_bytes(data, &options) {
        check(imported);
    }
});

fn check(imported: import::Imported) {
    if imported.objects.is_empty() {
        return;
    }
    let mut desc = imported.into_description();
    // Give it an emitter so the checks look at every polygon.
    desc.lights.push(radiosity::scene::LightDesc::Point {
        name: "fuzz".into(),
        position: [0.0, 0.0, 0.0],
        power: [1.0; 3],
    });
    if let Err(e) = radiosity::scene::load::check_description(&desc) {
        panic!("an imported scene fails the checks: {e}");
    }
}
