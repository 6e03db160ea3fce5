//! `navfuse calibrate`: the replay's flags, then [`navfuse_replay::calibration::calibrate`].

use crate::cli::ReplayArgs;
use anyhow::Result;
use std::io::Write;

#[derive(Debug, clap::Args)]
#[command(
    mut_arg("out", |a| a.help("With --apply: write the second pass's solution CSV here")),
    mut_arg("out_dir", |a| a.hide(true))
)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub replay: ReplayArgs,
    /// Replay once more with the estimates held fixed and write that solution to --out
    /// (required with --apply; without it calibrate writes no solution).
    #[arg(long)]
    pub apply: bool,
}

pub fn calibrate(args: CalibrateArgs, out: &mut impl Write) -> Result<()> {
    let c = navfuse_replay::calibration::calibrate(args.replay.options(), args.apply)?;
    Ok(c.print(out)?)
}
