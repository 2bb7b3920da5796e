//! The `radiosity` command line as a library: parsing argv the way the binary does, without
//! running anything (for tests and fuzzing).

#[allow(dead_code)]
mod args;

/// Parses a command line (`argv[0]` first) as the binary does: `Ok` for one it would run,
/// else clap's error (bad flags, `--help`, `--version`). Never panics.
pub fn parse_args<I, T>(argv: I) -> Result<(), clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    use clap::Parser;
    args::Cli::try_parse_from(argv).map(|_| ())
}

/// The clap command with every subcommand and flag (for tests that walk the flags).
pub fn command() -> clap::Command {
    use clap::CommandFactory;
    args::Cli::command()
}
