//! `navfuse evaluate`: a solution against a reference, scored by navfuse-report's
//! [`navfuse_report::score`] (the one scorer of `evaluate`, `compare` and the report).

use crate::cli::EvaluateArgs;
use anyhow::Result;
use navfuse_report::consistency::Consistency;
use navfuse_report::score::{self, EvaluateOptions, Score};
pub use navfuse_report::score::{print, print_consistency};

pub fn evaluate(args: &EvaluateArgs) -> Result<(Score, Consistency)> {
    let e = score::evaluate(&EvaluateOptions {
        solution: args.solution.clone(),
        reference: args.reference.clone(),
        reference_format: args.reference_format.map(Into::into),
        start_s: args.start,
        end_s: args.end,
        gnss_outage: args.gnss_outage.clone(),
        gate_probability: score::gate_probability(args.config.as_deref())?,
        innovations: args.innovations.clone(),
    })?;
    for w in &e.warnings {
        eprintln!("warning: {w}");
    }
    Ok((e.score, e.consistency))
}
