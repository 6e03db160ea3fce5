//! `navfuse run --config sensors.toml --live live.toml`: serial and MAVLink sources -> reorder window ->
//! the replay's engine -> the solution CSV (flushed every second) and optional JSON lines on
//! stdout. Ctrl-C stops the run, flushes and prints the summary (exit 0).
//!
//! The sources and sinks live in their own file (see `navfuse_live::config`) so that the
//! sensor config keeps its strict schema.

use anyhow::{bail, Context, Result};
use clap::Args;
use navfuse_replay::{Segment, Summary};
use std::path::PathBuf;

#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    /// Sensor setup (TOML), as for replay.
    #[arg(long)]
    pub config: PathBuf,
    /// Live sources and sinks (TOML): [sources.imu_serial], [sources.gnss_nmea],
    /// [sources.gnss_ubx], [sources.mavlink], [merge], [sinks] (+ [sinks.mavlink],
    /// [sinks.foxglove]).
    #[arg(long)]
    pub live: PathBuf,
    /// Stop after this long (s, wall clock).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Stop after this many samples fed to the filter.
    #[arg(long)]
    pub max_samples: Option<u64>,
    /// Stop when no source delivered a sample for this long (s); overrides merge.idle_stop_s.
    #[arg(long)]
    pub idle_stop_s: Option<f64>,
}

/// Run live until Ctrl-C or a bound, then print the summary (to stderr when JSON lines go to
/// stdout).
pub fn run(args: &RunArgs) -> Result<()> {
    for (name, v) in [
        ("--duration-s", args.duration_s),
        ("--idle-stop-s", args.idle_stop_s),
    ] {
        if v.is_some_and(|s| !(s.is_finite() && s > 0.0)) {
            bail!("{name} must be a positive number of seconds");
        }
    }
    let plan = navfuse_config::load(&args.config)?;
    if let Some((Some(t), _)) = &plan.initial {
        // A live run starts now, on the sensors' clock: a state valid at a recorded time
        // would be applied wherever the vehicle is when the first sample arrives.
        bail!(
            "{}: [initial] time_s = {t} s belongs to a recording; a live run applies [initial] \
             at its first sample. Either drop the [initial] section so the filter aligns \
             itself, or drop time_s if the state holds when the run starts",
            args.config.display()
        );
    }
    let cfg = navfuse_live::LiveConfig::load(&args.live)?;
    let (read, written) = (cfg.files_read(), cfg.files_written());
    let mut inputs = vec![("--config", args.config.as_path()), ("--live", &args.live)];
    inputs.extend(read.iter().map(|(k, p)| (*k, p.as_path())));
    let mut outputs = vec![("[sinks] csv", cfg.sinks.csv.as_path())];
    outputs.extend(written.iter().map(|(k, p)| (*k, p.as_path())));
    navfuse_io::output::refuse_overwrite(&inputs, &outputs)?;
    // The same directory policy as every command: a missing parent of an output is created.
    for (_, p) in &outputs {
        navfuse_io::output::create_parents(p)?;
    }
    let stop = navfuse_live::stop_on_ctrl_c()?;
    let bounds = navfuse_live::Bounds {
        duration_s: args.duration_s,
        max_samples: args.max_samples,
        idle_stop_s: args.idle_stop_s,
    };
    let stdout = std::io::stdout();
    let report = {
        let mut out = std::io::stdout();
        let mut err = std::io::stderr();
        navfuse_live::run(&plan, &cfg, bounds, stop, Some(&mut out), Some(&mut err))
            .with_context(|| format!("live run of {}", args.live.display()))?
    };
    let summary = summary(&report, &cfg);
    if cfg.sinks.jsonl {
        summary.print(&mut std::io::stderr().lock())?;
    } else {
        summary.print(&mut stdout.lock())?;
    }
    if report.rows == 0 {
        bail!("{}", no_solution(&report));
    }
    Ok(())
}

/// Why a live run produced no solution row: the sources that delivered nothing, each with
/// its port and last error when it has one.
fn no_solution(r: &navfuse_live::LiveReport) -> String {
    let silent: Vec<String> = r
        .sources
        .iter()
        .filter(|s| s.counters.samples == 0)
        .map(|s| {
            let mut t = format!("source {} delivered no sample", s.name);
            if s.counters.open_failures > 0 {
                t.push_str(&format!(" ({} failed opens)", s.counters.open_failures));
            }
            if let Some(x) = &s.summary {
                t.push_str(&format!("; {x}"));
            }
            t
        })
        .collect();
    let why = if silent.is_empty() {
        format!(
            "{} samples reached the filter but alignment never completed",
            r.samples
        )
    } else {
        silent.join("; ")
    };
    format!(
        "the live run produced no navigation solution ({}): {why}",
        r.stop_reason
    )
}

/// The live report in the replay's summary form, source counters as notes.
pub fn summary(r: &navfuse_live::LiveReport, cfg: &navfuse_live::LiveConfig) -> Summary {
    let mut notes = vec![
        format!("live run ended: {}", r.stop_reason),
        format!("solution: {}", cfg.sinks.csv.display()),
    ];
    for s in &r.sources {
        let c = &s.counters;
        notes.push(format!(
            "source {}: {} bytes, {} lines/frames, {} samples, {} bad ({} bytes skipped), {} reopens, {} failed opens",
            s.name, c.bytes, c.lines, c.samples, c.bad_lines, c.corrupt_bytes, c.reopens, c.open_failures
        ));
        if let Some(x) = &s.summary {
            notes.push(format!("source {}: {x}", s.name));
        }
        if c.rate_dropped + c.size_dropped + c.bad_signatures + c.unsigned_rejected > 0 {
            notes.push(format!(
                "source {}: {} frames over the rate limit, {} datagrams over the size limit, {} bad signatures, {} unsigned rejected",
                s.name, c.rate_dropped, c.size_dropped, c.bad_signatures, c.unsigned_rejected
            ));
        }
    }
    if let Some(f) = &r.foxglove {
        notes.push(format!("foxglove: ws://{}, {}", f.addr, f.stats.describe()));
    }
    if r.late > 0 {
        notes.push(format!(
            "reorder window: {} samples arrived too late and were dropped",
            r.late
        ));
    }
    Summary {
        stats: r.stats,
        rows: r.rows,
        wall_s: r.wall_s,
        t_first: r.t_first,
        t_last: r.t_last,
        states: r.states,
        alignment: r.alignment,
        events: r.events.clone(),
        segments: r
            .segments
            .iter()
            .map(|g| Segment {
                t_first: g.t_first,
                t_last: g.t_last,
                stats: g.stats,
                alignment: g.alignment,
                no_position: g.no_position,
            })
            .collect(),
        notes,
        ..Summary::default()
    }
}
