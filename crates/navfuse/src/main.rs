//! Thin entry point: parse arguments, run, map errors to exit codes.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = navfuse::cli::Cli::parse();
    match navfuse::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}
