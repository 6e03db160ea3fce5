//! `navfuse baseline`: the flags, then [`navfuse_replay::baseline`]; the summary to stdout,
//! unreadable input lines and (with `--verbose`) the settings and the full filter's replay to
//! stderr.

use crate::cli::{InputFormat, Window};
use anyhow::Result;
use clap::{ArgGroup, Args, ValueEnum};
use navfuse_replay::baseline::{self, BaselineOptions, BaselineOutcome};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BaselineMethod {
    /// The study's filters: 3-state [distance, velocity, acceleration] per body axis on
    /// mean-removed accelerometer data, or 2-state [distance, speed] on GNSS speed.
    SeedKf,
}

#[derive(Debug, Args)]
#[command(group(ArgGroup::new("input").required(true).multiple(true).args(["speed", "imu", "gnss"])))]
pub struct BaselineArgs {
    #[arg(long, value_enum, default_value_t = BaselineMethod::SeedKf)]
    pub method: BaselineMethod,
    /// Seed filter settings (TOML with only the keys process_noise_var,
    /// measurement_noise_var, initial_state_var; each optional). Flags below override it.
    #[arg(long)]
    pub seed_config: Option<PathBuf>,
    /// q of Q = q * I, added once per prediction step (default 1e-3).
    #[arg(long)]
    pub process_noise_var: Option<f64>,
    /// R, the measurement variance (default 1, the study's R = I).
    #[arg(long)]
    pub measurement_noise_var: Option<f64>,
    /// p0 of P0 = p0 * I (default 1, the study's P0 = I).
    #[arg(long)]
    pub initial_state_var: Option<f64>,
    /// Speed CSV (header t_s,speed_mps): run the speed filter.
    #[arg(long, conflicts_with_all = ["imu", "gnss"])]
    pub speed: Option<PathBuf>,
    /// IMU file: run the accelerometer filter per body axis.
    #[arg(long)]
    pub imu: Option<PathBuf>,
    /// GNSS file with velocity: run the speed filter on its horizontal speed.
    #[arg(long)]
    pub gnss: Option<PathBuf>,
    /// Format of --imu / --gnss; guessed from the file contents when omitted.
    #[arg(long, value_enum, conflicts_with = "speed")]
    pub format: Option<InputFormat>,
    /// Drop GNSS epochs in [START, START+DURATION) (the speed filter predicts through them;
    /// with --compare the full filter coasts too); repeatable.
    #[arg(long = "gnss-outage", value_name = "START:DURATION", requires = "gnss")]
    pub gnss_outage: Vec<Window>,
    /// Run the seed accel filter on --imu, the seed speed filter on --gnss and the full filter
    /// (--config) on both, and print distance travelled and speed of each against --reference.
    #[arg(long, requires_all = ["config", "imu", "gnss", "reference"])]
    pub compare: bool,
    /// Full-filter sensor setup (TOML, as for `navfuse replay`); only with --compare. The seed
    /// filters' settings are --seed-config.
    #[arg(long, requires = "compare")]
    pub config: Option<PathBuf>,
    /// Reference (truth) trajectory (CSV with named columns or KF-GINS .nav, guessed); only
    /// with --compare.
    #[arg(long, alias = "truth", value_name = "FILE", requires = "compare")]
    pub reference: Option<PathBuf>,
    /// Print the resolved filter settings to stderr first (and, with --compare, the full
    /// filter's replay summary).
    #[arg(long, short)]
    pub verbose: bool,
}

impl BaselineArgs {
    pub fn options(&self) -> BaselineOptions {
        let BaselineMethod::SeedKf = self.method;
        BaselineOptions {
            seed_config: self.seed_config.clone(),
            process_noise_var: self.process_noise_var,
            measurement_noise_var: self.measurement_noise_var,
            initial_state_var: self.initial_state_var,
            speed: self.speed.clone(),
            imu: self.imu.clone(),
            gnss: self.gnss.clone(),
            format: self.format.map(Into::into),
            gnss_outage: self.gnss_outage.clone(),
            compare: self.compare,
            config: self.config.clone(),
            reference: self.reference.clone(),
        }
    }
}

/// Run the command and print its summary to stdout.
pub fn baseline(args: &BaselineArgs) -> Result<()> {
    let o = args.options();
    if args.verbose {
        let cfg = baseline::resolve_config(&o)?;
        eprintln!(
            "seed-kf: Q = {} * I per step, R = {}, P0 = {} * I",
            cfg.process_noise_var, cfg.measurement_noise_var, cfg.initial_state_var
        );
    }
    let run = baseline::run(&o)?;
    for (path, log) in &run.skipped {
        eprintln!("skipped lines in {}: {}", path.display(), log.count);
        for l in &log.first {
            eprintln!("  {l}");
        }
    }
    if let BaselineOutcome::Compare(c) = &run.outcome {
        if args.verbose {
            eprintln!("full filter:");
            c.full.print(&mut std::io::stderr().lock())?;
        } else {
            for e in &c.full.events {
                eprintln!("full filter warning: {}", e.what);
            }
        }
    }
    baseline::print(&run.outcome, &mut std::io::stdout().lock())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use std::path::Path;

    #[derive(Debug, Parser)]
    struct Wrap {
        #[command(flatten)]
        args: BaselineArgs,
    }

    #[test]
    fn inputs_are_exclusive_and_required() {
        assert!(Wrap::try_parse_from(["x"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--imu", "b.txt"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--gnss", "b.txt"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--format", "csv"]).is_err());
        // --imu with --gnss parses (for --compare) but runs only with --compare.
        let w = Wrap::try_parse_from(["x", "--imu", "a.csv", "--gnss", "b.csv"]).expect("args");
        let e = baseline::run(&w.args.options())
            .err()
            .expect("both inputs")
            .to_string();
        assert!(e.contains("--compare"), "{e}");
    }

    #[test]
    fn compare_needs_its_inputs_and_config_is_the_full_filters() {
        let full = [
            "x",
            "--compare",
            "--config",
            "f.toml",
            "--imu",
            "i.csv",
            "--gnss",
            "g.csv",
            "--truth",
            "t.csv",
            "--gnss-outage",
            "200:30",
        ];
        let w = Wrap::try_parse_from(full).expect("args");
        assert!(w.args.compare);
        assert_eq!(w.args.config.as_deref(), Some(Path::new("f.toml")));
        assert_eq!(w.args.seed_config, None);
        assert_eq!(
            w.args.gnss_outage,
            [Window {
                start: 200.0,
                duration: 30.0
            }]
        );
        // Each of --config, --imu, --gnss, --reference (here by its old name --truth) is required
        // with --compare.
        for drop in [2, 4, 6, 8] {
            let args: Vec<&str> = full
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != drop && i != drop + 1)
                .map(|(_, a)| *a)
                .collect();
            assert!(Wrap::try_parse_from(&args).is_err(), "{args:?}");
        }
        // --config and --reference belong to --compare; the seed settings are --seed-config.
        assert!(Wrap::try_parse_from(["x", "--speed", "a.csv", "--config", "s.toml"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--imu", "a.csv", "--truth", "t.csv"]).is_err());
        assert!(Wrap::try_parse_from(["x", "--imu", "a.csv", "--gnss-outage", "1:2"]).is_err());
        let w = Wrap::try_parse_from(["x", "--speed", "a.csv", "--seed-config", "s.toml"])
            .expect("args");
        assert_eq!(w.args.seed_config.as_deref(), Some(Path::new("s.toml")));
    }
}
