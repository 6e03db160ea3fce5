//! The navfuse application: command wiring from sources to the filter to sinks. `main` is a
//! thin shell around [`run`].

pub mod allan;
pub mod baseline;
pub mod calibrate;
pub mod cli;
pub mod evaluate;
pub mod imu_cal;
pub mod live;
pub mod report;
pub mod simulate;

use anyhow::Result;
use cli::{Cli, Command};
use std::process::ExitCode;

/// On SIGINT or SIGTERM remove every temporary output and exit with 130 (the shell's code
/// for an interrupted command), so an interrupted run leaves nothing behind. Not for `run`,
/// which installs its own handler to stop cleanly and keep the solution it wrote.
fn remove_temporaries_on_signal() -> Result<()> {
    use anyhow::Context;
    ctrlc::set_handler(|| {
        navfuse_io::output::remove_temporaries();
        eprintln!("interrupted: no output written");
        std::process::exit(130);
    })
    .context("installing the SIGINT/SIGTERM handler")
}

/// Run one command; errors become exit code 1 in `main`.
pub fn run(cli: Cli) -> Result<ExitCode> {
    if !matches!(cli.command, Command::Run(_)) {
        remove_temporaries_on_signal()?;
    }
    let quiet = cli.quiet;
    match cli.command {
        Command::Replay(mut args)
            if !args.logs.is_empty()
                && (args.logs.len() > 1
                    || args.out_dir.is_some()
                    || args.logs.iter().any(|p| p.is_dir())) =>
        {
            args.quiet |= quiet;
            let opts = args.options();
            let rows = navfuse_replay::batch::batch(&opts)?;
            navfuse_replay::batch::print_batch(&rows, &mut std::io::stdout().lock())?;
            navfuse_replay::batch::write_tables(opts.batch_dir()?, &rows)?;
            if rows.iter().all(|r| r.result.is_err()) {
                anyhow::bail!("no log replayed");
            }
        }
        Command::Replay(mut args) => {
            args.quiet |= quiet;
            let opts = args.options();
            opts.out_file()?;
            let summary = navfuse_replay::replay(&opts)?;
            summary.print(&mut std::io::stdout().lock())?;
        }
        Command::Calibrate(mut args) => {
            args.replay.quiet |= quiet;
            calibrate::calibrate(args, &mut std::io::stdout().lock())?
        }
        Command::Baseline(args) => baseline::baseline(&args)?,
        Command::Simulate(mut args) => {
            args.quiet |= quiet;
            simulate::simulate(&args)?
        }
        Command::Report(mut args) => {
            args.quiet |= quiet;
            report::report(&args)?
        }
        Command::Track(mut args) => {
            args.quiet |= quiet;
            report::track(&args)?
        }
        Command::Allan(mut args) => {
            args.quiet |= quiet;
            allan::allan(&args)?
        }
        Command::ImuCal(mut args) => {
            args.quiet |= quiet;
            imu_cal::imu_cal(&args)?
        }
        Command::Run(args) => live::run(&args)?,
        Command::Config(cli::ConfigCommand::Check { file }) => {
            if navfuse_live::LiveConfig::is_live_file(&file) {
                let cfg = navfuse_live::LiveConfig::load(&file)?;
                println!("{}: ok (live sources and sinks)", file.display());
                println!("{}", cfg.describe());
            } else {
                let plan = navfuse_config::load(&file)?;
                println!("{}: ok", file.display());
                println!("{}", navfuse_config::describe(&plan));
            }
        }
        Command::Config(cli::ConfigCommand::Init) => {
            print!("{}", include_str!("../../../configs/template.toml"))
        }
        Command::Config(cli::ConfigCommand::FromLog { log }) => {
            print!("{}", navfuse_replay::log::setup_toml(&log)?)
        }
        Command::Info(args) => print!("{}", navfuse_replay::log::info(&args.log)?),
        Command::Compare(args) => {
            let c = navfuse_replay::compare::compare(&args.options())?;
            let (summary, score, per_segment) = (&c.summary, &c.score, c.segment_lines());
            if args.json {
                // The JSON holds the score; partial trouble with the log still goes to stderr.
                for w in summary.trouble() {
                    eprintln!("{w}");
                }
                println!("{}", serde_json::to_string_pretty(score)?);
            } else {
                summary.print(&mut std::io::stdout().lock())?;
                println!("agreement with the onboard estimate (after alignment, mean vertical offset removed):");
                evaluate::print(score, &mut std::io::stdout().lock())?;
                print!("{per_segment}");
            }
        }
        Command::Evaluate(args) => {
            let (score, consistency) = evaluate::evaluate(&args)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&score)?);
            } else {
                let mut out = std::io::stdout().lock();
                evaluate::print(&score, &mut out)?;
                evaluate::print_consistency(&consistency, &mut out)?;
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
