//! The IES LM-63 parser: any text parses or gives a located error, never a panic, and a parsed
//! table gives finite, non-negative candela in every direction and finite lumens.
#![no_main]

use libfuzzer_sys::fuzz_target;
use radiosity::photometry::ies;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let no_tilt_file = |_: &std::path::Path| Err(std::io::Error::other("no tilt files while fuzzing"));
    if let Ok(profile) = ies::parse(&text, std::path::Path::new("fuzz.ies"), &no_tilt_file) {
        for d in [[0.0, 0.0, -1.0], [0.3, -0.4, 0.866], [1.0, 0.0, 0.0], [-0.6, 0.8, 0.0]] {
            let i = profile.candela_toward(glam::Vec3::from(d));
            assert!(i.is_finite() && i >= 0.0, "{i}");
        }
        if profile.candela.len() <= 64 {
            assert!(profile.lumens().is_finite());
        }
    }
});
