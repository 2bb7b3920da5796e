//! The `.radsol` reader against thousands of damaged files: bit flips, overwritten bytes,
//! truncations and header counts of a real solution, with the checksum both left stale and
//! recomputed (so the damage reaches the decoder behind it). Each must give an error or a
//! solution, never a panic; what decodes is also prepared as a session. Deterministic (seeded),
//! so CI runs the same inputs each time; `fuzz/fuzz_targets/radsol.rs` explores further.

use radiosity::export::solution::{self, HEADER_LEN};
use radiosity::ray::RayBackend;
use radiosity::solve::{Silent, solve};
use radiosity::{Session, testing};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// A real file: a small closed room, solved.
fn real_file() -> Vec<u8> {
    let desc = testing::closed_room(0.5);
    let scene = testing::prepare(&desc);
    let mesh = testing::mesh(&scene, 0.25, 0.5);
    let s = testing::solve_settings(
        radiosity::Solver::Progressive,
        radiosity::FormFactorMethod::RayCast,
        1e-2,
    );
    let sol = solve(&scene, &mesh, &s, &Silent).unwrap();
    solution::encode(&desc, &scene, &mesh, &sol).unwrap()
}

/// Sets the header's checksum to the payload's, as a writer would.
fn fix_checksum(bytes: &mut [u8]) {
    if bytes.len() >= HEADER_LEN {
        let crc = crc32fast::hash(&bytes[HEADER_LEN..]);
        bytes[30..34].copy_from_slice(&crc.to_le_bytes());
    }
}

/// One damaged copy of `good`.
fn mutate(good: &[u8], rng: &mut Pcg64) -> Vec<u8> {
    let mut b = good.to_vec();
    match rng.random_range(0..5) {
        0 => {
            for _ in 0..rng.random_range(1..=8) {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
        }
        1 => {
            let i = rng.random_range(0..b.len());
            let n = rng.random_range(1..=16).min(b.len() - i);
            for x in &mut b[i..i + n] {
                *x = rng.random();
            }
        }
        2 => b.truncate(rng.random_range(0..b.len())),
        3 => {
            // A header count or the payload length set to anything.
            let at = [10usize, 14, 18, 22, 26][rng.random_range(0..5)];
            let v: u32 = if rng.random() {
                rng.random()
            } else {
                rng.random_range(0..4096)
            };
            b[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        _ => {
            // Payload bytes duplicated or removed in the middle.
            let i = rng.random_range(HEADER_LEN..b.len());
            let n = rng.random_range(1..=32).min(b.len() - i);
            if rng.random() {
                let chunk = b[i..i + n].to_vec();
                b.splice(i..i, chunk);
            } else {
                b.drain(i..i + n);
            }
        }
    }
    if rng.random_bool(0.7) {
        fix_checksum(&mut b);
    }
    b
}

#[test]
fn thousands_of_damaged_radsol_files_give_errors_not_panics() {
    let good = real_file();
    assert!(solution::decode(&good).is_ok());
    let mut rng = Pcg64::seed_from_u64(19);
    let (mut rejected, mut accepted) = (0usize, 0usize);
    for case in 0..3000 {
        let bytes = mutate(&good, &mut rng);
        let outcome = std::panic::catch_unwind(|| match solution::decode(&bytes) {
            Ok(saved) => {
                // What decodes must also prepare (or fail) without a panic.
                let _ = Session::from_saved(saved, RayBackend::Obvhs);
                true
            }
            Err(e) => {
                assert!(!e.to_string().is_empty());
                false
            }
        });
        match outcome {
            Ok(true) => accepted += 1,
            Ok(false) => rejected += 1,
            Err(_) => panic!("case {case}: the reader panicked on {} bytes", bytes.len()),
        }
    }
    eprintln!("{rejected} rejected, {accepted} decoded");
    // Most damage is caught; a flip inside a float can still decode, so no exact split.
    assert!(rejected > 1500, "{rejected} rejected, {accepted} decoded");
}

#[test]
fn payload_lengths_at_the_ends_of_the_range_are_errors() {
    // Found by the radsol fuzz target: a payload length near u64::MAX overflowed the header
    // length added to it in the "truncated" message.
    let good = real_file();
    for len in [u64::MAX, u64::MAX - 33, u64::MAX / 2, good.len() as u64] {
        let mut b = good.clone();
        b[22..30].copy_from_slice(&len.to_le_bytes());
        let e = solution::decode(&b).unwrap_err();
        assert!(!e.to_string().is_empty());
    }
}

#[test]
fn every_truncation_of_a_radsol_file_is_an_error() {
    let good = real_file();
    // Every prefix of the header and a stride through the payload (a cut anywhere is missing
    // bytes the header's length promised).
    let cuts = (0..HEADER_LEN + 1).chain((HEADER_LEN + 1..good.len()).step_by(97));
    for cut in cuts {
        assert!(solution::decode(&good[..cut]).is_err(), "cut at {cut} decoded");
    }
}
