//! Thin entry point: parse arguments, run, map errors to exit codes.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = navfuse::cli::Cli::parse();
    match navfuse::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", chain(&e));
            std::process::ExitCode::from(1)
        }
    }
}

/// The error and its causes, `outer: inner`, leaving out a cause that the message so far
/// already ends with (library errors include their source in their own text, so that they
/// read whole on their own).
fn chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
