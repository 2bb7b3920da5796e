//! The command-line parser: any argv (the input split at NUL bytes, lossily UTF-8) parses or
//! gives clap's error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let argv = std::iter::once("radiosity".to_string())
        .chain(data.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).into_owned()));
    let _ = radiosity_cli::parse_args(argv);
});
