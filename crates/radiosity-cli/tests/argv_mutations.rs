//! The command-line parser against thousands of random command lines made of the real commands
//! and flags with odd values (empty, negative, huge, NaN, non-numbers, stray `=`, unicode):
//! each must parse or give clap's error, never panic. Deterministic (seeded) for CI;
//! `fuzz/fuzz_targets/cli_args.rs` explores further.

use radiosity_cli::{command, parse_args};

/// A small deterministic generator (SplitMix64), so the test needs no extra crate.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn pick<'a>(&mut self, items: &'a [String]) -> &'a str {
        &items[self.below(items.len())]
    }
}

#[test]
fn thousands_of_random_command_lines_parse_or_fail_without_panicking() {
    let cmd = command();
    let subcommands: Vec<String> = cmd.get_subcommands().map(|s| s.get_name().to_string()).collect();
    let mut flags: Vec<String> = Vec::new();
    for sub in cmd.get_subcommands() {
        for arg in sub.get_arguments() {
            if let Some(l) = arg.get_long() {
                flags.push(format!("--{l}"));
            }
            if let Some(s) = arg.get_short() {
                flags.push(format!("-{s}"));
            }
        }
    }
    flags.extend(["--help", "--version", "-", "--", "---", "--=", "-x"].map(String::from));
    let values: Vec<String> = [
        "0",
        "1",
        "-1",
        "0.5",
        "1e-9",
        "1e30",
        "-1e30",
        "nan",
        "inf",
        "-inf",
        "18446744073709551616",
        "",
        " ",
        "=",
        "y=0.8",
        "y=",
        "w=1",
        "0,0,1,1",
        "1,2,3",
        ",,,",
        "cornell-box",
        "office",
        "a.png",
        "x.radsol",
        "/dev/null",
        "/nonexistent/dir/x.png",
        "é",
        "\u{202e}",
        "progressive",
        "hemicube",
        "radiosity",
        "4294967296",
        "-0",
        "0x10",
    ]
    .map(String::from)
    .to_vec();
    let mut rng = SplitMix(19);
    let (mut ok, mut refused) = (0usize, 0usize);
    for case in 0..4000 {
        let mut argv = vec!["radiosity".to_string()];
        if rng.below(10) > 0 {
            argv.push(rng.pick(&subcommands).to_string());
        }
        for _ in 0..rng.below(8) {
            match rng.below(4) {
                0 => argv.push(rng.pick(&values).to_string()),
                1 => argv.push(format!("{}={}", rng.pick(&flags), rng.pick(&values))),
                _ => {
                    argv.push(rng.pick(&flags).to_string());
                    argv.push(rng.pick(&values).to_string());
                }
            }
        }
        let parsed = std::panic::catch_unwind(|| parse_args(&argv).is_ok());
        match parsed {
            Ok(true) => ok += 1,
            Ok(false) => refused += 1,
            Err(_) => panic!("case {case}: the parser panicked on {argv:?}"),
        }
    }
    eprintln!("{ok} parsed, {refused} refused");
    // The generator reaches both outcomes: real flags with good values parse.
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}
