//! The `rhinomorph` command: a thin shell over [`rhinomorph::cli`].

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // A closed stdout (`rhinomorph compare A B | head`) ends the process
    // quietly, as for any Unix filter, instead of a panic in `println!`.
    #[cfg(unix)]
    // SAFETY: resetting one signal to its default disposition before any
    // thread exists has no preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = rhinomorph::cli::Cli::parse();
    rhinomorph::progress::set_quiet(cli.global.quiet);
    let level = if cli.global.quiet {
        tracing::Level::ERROR
    } else {
        match cli.global.verbose {
            0 => tracing::Level::INFO,
            1 => tracing::Level::DEBUG,
            _ => tracing::Level::TRACE,
        }
    };
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_max_level(level)
        .with_target(false)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .without_time()
        .init();
    match rhinomorph::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
