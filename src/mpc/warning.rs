//! Warnings of [`super::Mpc::new`] (checked spec + settings → what the controller cannot
//! promise): a requirement whose window reaches past the prediction horizon.
//!
//! Samples beyond the horizon are unknown to a step's MILP, and the encoder takes them as
//! satisfied ([`crate::milp::BeyondHorizon::Optimistic`]). A requirement that looks further
//! ahead than the horizon can then be planned as met at every step while the plant never meets
//! it: `eventually[0 s, 60 s] always[0 s, 30 s] (h2 >= 15)` with a 5 s period needs 18 samples,
//! and a 10-sample plan can always put the dwell just past its end. Such a run is not wrong
//! by the encoder's rules, but "optimal" at every step says nothing about the requirement, so
//! the user is told where and by how much.

use miette::Diagnostic;
use thiserror::Error;

use crate::check::horizon;
use crate::hir::Spec;
use crate::span::Span;

/// A requirement that looks further ahead than the prediction horizon.
///
/// `spec reach = eventually[0 s, 60 s] (h2 >= 15 cm);` at `period 5 s` with a horizon of 10
/// samples (50 s): the requirement needs 12.
#[derive(Clone, Debug, Error, Diagnostic, PartialEq)]
#[error(
    "requirement `{requirement}` looks {needed} samples ahead ({needed_s} s), but the prediction \
     horizon is {horizon} samples ({horizon_s} s)"
)]
#[diagnostic(
    code(stlc::mpc::short_horizon),
    severity(Warning),
    help(
        "samples past the horizon count as satisfied, so a plan can be `optimal` at every step \
         while the plant never meets the requirement; use a horizon of at least {needed} \
         samples (`--horizon {needed}`)"
    )
)]
pub struct ShortHorizon {
    /// The requirement's name.
    pub requirement: String,
    /// The samples its window reaches ahead of the sample it is judged at.
    pub needed: u64,
    /// The same in seconds.
    pub needed_s: f64,
    /// The prediction horizon, samples.
    pub horizon: usize,
    /// The same in seconds.
    pub horizon_s: f64,
    /// The requirement's declaration.
    #[label("looks {needed} samples ahead")]
    pub at: Span,
}

/// The requirements of `spec` whose bounded windows reach further than `horizon` samples.
/// The reach through `end` is not counted: a run with an end re-plans towards it, and the
/// part of the window after the horizon comes into view as the run advances.
pub fn short_horizons(spec: &Spec, horizon_samples: usize) -> Vec<ShortHorizon> {
    spec.requirements
        .iter()
        .filter_map(|r| {
            let needed = horizon(spec, r.formula).future.samples;
            (needed > horizon_samples as u64).then(|| ShortHorizon {
                requirement: r.name.clone(),
                needed,
                needed_s: needed as f64 * spec.period_s,
                horizon: horizon_samples,
                horizon_s: horizon_samples as f64 * spec.period_s,
                at: r.span,
            })
        })
        .collect()
}
