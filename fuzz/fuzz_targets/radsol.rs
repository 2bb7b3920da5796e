//! The `.radsol` reader: any bytes give a saved solution or an error, never a panic, and what
//! decodes also prepares as a session (or fails) without one. An input that does not start
//! with the magic is also tried as a payload behind a made-up header with the right checksum,
//! so that mutations reach the decoder behind the checksum.
#![no_main]

use libfuzzer_sys::fuzz_target;
use radiosity::export::solution::{self, HEADER_LEN, MAGIC, VERSION};

fuzz_target!(|data: &[u8]| {
    try_file(data);
    if data.len() >= 12 && !data.starts_with(&MAGIC) {
        // Counts from the first 12 bytes (kept small), the rest as the payload.
        let count = |i: usize| u32::from_le_bytes(data[i..i + 4].try_into().unwrap()) % 4096;
        let payload = &data[12..];
        let mut file = Vec::with_capacity(HEADER_LEN + payload.len());
        file.extend_from_slice(&MAGIC);
        file.extend_from_slice(&VERSION.to_le_bytes());
        for i in [0, 4, 8] {
            file.extend_from_slice(&count(i).to_le_bytes());
        }
        file.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        file.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
        file.extend_from_slice(payload);
        try_file(&file);
    }
});

fn try_file(bytes: &[u8]) {
    if let Ok(saved) = solution::decode(bytes) {
        let _ = radiosity::Session::from_saved(saved, radiosity::ray::RayBackend::Obvhs);
    }
}
