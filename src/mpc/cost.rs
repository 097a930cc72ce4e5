//! The MPC cost: the settings' cost terms resolved against the binding (`CostSpec`: which
//! predicted signal or input each term is on), and the tangent arithmetic of its exact form,
//! which lives with Kelley's outer approximation in [`crate::milp::kelley`] (re-exported here).
//! The step adds the terms to its model (the paper's quadratic J as squares, or its l1 form).

use crate::hir::{Role, Spec};

use super::binding::Binding;
use super::error::MpcError;
use super::settings::{CostKind, MpcSettings, ReferenceSchedule};

pub use crate::milp::kelley::{
    MAX_ROUNDS, SEED_POINTS, Tangent, converged, relative_gap, seed_points, tangent,
};

/// The cost of a controller, resolved against its binding: which predicted signal or input
/// each term is on.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CostSpec {
    pub(super) kind: CostKind,
    /// `(predicted binding index, weight, reference)`.
    pub(super) outputs: Vec<(usize, f64, f64)>,
    /// Per entry of `outputs`: its time-varying reference, if it has one.
    pub(super) schedules: Vec<Option<ReferenceSchedule>>,
    /// `(input index, weight)`.
    pub(super) inputs: Vec<(usize, f64)>,
    /// `(input index, weight)` of the rate terms.
    pub(super) rates: Vec<(usize, f64)>,
    /// `(input index, largest move per sample)` of the rate limits.
    pub(super) rate_limits: Vec<(usize, f64)>,
}

impl CostSpec {
    /// The reference of output term `entry` at predicted sample `sample`: its schedule's,
    /// else the constant one.
    pub(super) fn reference_at(&self, entry: usize, sample: u32, constant: f64) -> f64 {
        self.schedules
            .get(entry)
            .and_then(Option::as_ref)
            .and_then(|s| s.at(sample))
            .unwrap_or(constant)
    }

    /// Resolves the settings' cost against `binding`.
    pub(crate) fn new(
        spec: &Spec,
        binding: &Binding,
        settings: &MpcSettings,
    ) -> Result<Self, MpcError> {
        let c = &settings.cost;
        let outputs = c
            .outputs
            .iter()
            .map(|o| {
                binding
                    .predicted
                    .iter()
                    .position(|p| spec.signal(p.signal).name == o.signal)
                    .map(|i| (i, o.weight, o.reference))
                    .ok_or_else(|| MpcError::CostSignal {
                        name: o.signal.clone(),
                        what: "an output or state",
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let input = |name: &str| {
            binding
                .inputs
                .iter()
                .position(|b| {
                    let s = spec.signal(b.signal);
                    s.name == name && s.role == Role::Input
                })
                .ok_or_else(|| MpcError::CostSignal {
                    name: name.to_owned(),
                    what: "an input",
                })
        };
        let inputs = c
            .inputs
            .iter()
            .map(|u| Ok((input(&u.input)?, u.weight)))
            .collect::<Result<Vec<_>, MpcError>>()?;
        let rates = c
            .rates
            .iter()
            .map(|u| Ok((input(&u.input)?, u.weight)))
            .collect::<Result<Vec<_>, MpcError>>()?;
        let rate_limits = settings
            .rate_limits
            .iter()
            .map(|l| {
                let i = input(&l.input).map_err(|_| MpcError::UnknownInput {
                    key: "mpc.rate_limits",
                    name: l.input.clone(),
                })?;
                Ok((i, l.max))
            })
            .collect::<Result<Vec<_>, MpcError>>()?;
        for r in &c.reference_schedules {
            if !c.outputs.iter().any(|o| o.signal == r.signal) {
                return Err(MpcError::CostSignal {
                    name: r.signal.clone(),
                    what: "a tracked output (a reference schedule needs its tracking term)",
                });
            }
        }
        let schedules = c
            .outputs
            .iter()
            .map(|o| {
                c.reference_schedules
                    .iter()
                    .find(|r| r.signal == o.signal)
                    .cloned()
            })
            .collect();
        Ok(CostSpec {
            kind: c.kind,
            outputs,
            schedules,
            inputs,
            rates,
            rate_limits,
        })
    }
}
