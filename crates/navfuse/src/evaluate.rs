//! `navfuse evaluate`: a solution against a reference, scored by navfuse-report's
//! [`navfuse_report::score`] (the one scorer of `evaluate`, `compare` and the report).
//! The scorer's items are re-exported here for the commands that use them.

use crate::cli::{EvaluateArgs, TruthFormat};
use anyhow::Result;
use navfuse_report::consistency::Consistency;
use navfuse_report::score::{self, EvaluateOptions};
pub use navfuse_report::score::{
    combine, print, print_consistency, score, score_reference, score_with, ConsistencyLine,
    GapScore, Reference, RmsMax, Score, NO_HEIGHT, OTHER_DATUM,
};
use std::path::Path;

/// The gate probability of a sensor setup, or the filter's default without one.
pub fn gate_probability(config: Option<&Path>) -> Result<f64> {
    Ok(score::gate_probability(config)?)
}

/// Read a reference in either format (told apart by content when not given).
pub fn read_reference(
    path: &Path,
    format: Option<TruthFormat>,
) -> Result<Vec<navfuse_io::TrajectoryRow>> {
    Ok(score::read_reference(path, format.map(Into::into))?)
}

/// [`read_reference`] with the vertical the file carries.
pub fn read_reference_vertical(path: &Path, format: Option<TruthFormat>) -> Result<Reference> {
    Ok(score::read_reference_vertical(
        path,
        format.map(Into::into),
    )?)
}

pub fn evaluate(args: &EvaluateArgs) -> Result<(Score, Consistency)> {
    let e = score::evaluate(&EvaluateOptions {
        solution: args.solution.clone(),
        reference: args.reference.clone(),
        reference_format: args.reference_format.map(Into::into),
        start_s: args.start,
        end_s: args.end,
        gnss_outage: args.gnss_outage.clone(),
        gate_probability: gate_probability(args.config.as_deref())?,
        innovations: args.innovations.clone(),
    })?;
    for w in &e.warnings {
        eprintln!("warning: {w}");
    }
    Ok((e.score, e.consistency))
}
