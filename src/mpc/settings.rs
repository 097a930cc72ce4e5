//! The controller's settings: horizon, cost, infeasibility policy, margins, end time, solver
//! ([`MpcSettings`]). Plain data with defaults; [`crate::Mpc::new`] checks them.
//!
//! [`MpcSettings`], [`CostSettings`] and [`SolverSettings`] derive `Serialize` and
//! `Deserialize` with `#[serde(default)]` (every key optional, unknown keys refused), so a
//! file, a binding or a test can state them as data: the cost terms and limits are lists of
//! tables by signal name (`outputs = [{ signal = "y", weight = 1.0, reference = 40.0 }]`).

use serde::{Deserialize, Serialize};

/// Default relative tolerance of the exact cost: far below anything that could change the
/// applied input (J is about 10^4 on the paper's setup, so this is about 10^-2 in absolute
/// terms).
pub const DEFAULT_EXACT_TOLERANCE: f64 = 1e-6;

/// Everything the receding-horizon controller needs besides the spec and the model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcSettings {
    /// Prediction horizon `Np`, in samples.
    pub horizon: usize,
    /// Final time of the run, seconds after sample 0: the spec's `end`. `None` for an
    /// open-ended run, which only a spec that never mentions `end` allows
    /// (`docs/model.md`, "Open-ended runs").
    pub end_s: Option<f64>,
    /// The cost.
    pub cost: CostSettings,
    /// What to do when a step's MILP is infeasible.
    pub policy: InfeasibilityPolicy,
    /// Robustness margin of output and state predicates, in their unit.
    pub margin: f64,
    /// Growth of the tightening per prediction step: predicates at predicted sample `k + i`
    /// are tightened by `margin + margin_growth * i` (robust MPC's constraint tightening).
    pub margin_growth: f64,
    /// Tightening by prediction depth, added to `margin + margin_growth * i`: predicates at
    /// predicted sample `k + i` are tightened by entry `i - 1` (the last entry holds beyond).
    /// Empty (the default) adds nothing. `--margin auto` fills it with the predictor's
    /// validated error quantiles ([`crate::koopman::Validation::error_quantiles`]).
    pub margin_per_depth: Vec<f64>,
    /// Extra bounds on inputs, intersected with their declared ranges. An input without a
    /// declared range needs one here.
    pub input_limits: Vec<InputLimit>,
    /// Rate limits: `|u(k+i) - u(k+i-1)| <= max` for every planned input (and the first one
    /// against the input applied at the previous sample), in the input's unit per sample.
    /// Hard constraints of every step's problem, softened or not; the deadline's fallbacks
    /// (a shifted plan, the safe input) are not held to them.
    pub rate_limits: Vec<RateLimit>,
    /// The solver.
    pub solver: SolverSettings,
    /// When a step must have an input by: `None` (the default) solves every step to the end
    /// (optimal, softened or infeasible). With a deadline, a step that runs out returns the
    /// best incumbent of branch and bound ([`crate::mpc::StepStatus::Incumbent`], with its
    /// gap), else the previous plan shifted by one sample if the monitor finds that it meets
    /// the spec on its predicted trajectory ([`crate::mpc::StepStatus::ShiftedPlan`]), else
    /// the safe input ([`crate::mpc::StepStatus::SafeInput`], see [`MpcSettings::safe_input`]).
    pub deadline: Option<Deadline>,
    /// The input applied when nothing better is available by the deadline, one value per
    /// spec input (declaration order), held over the horizon. `None`: the controller picks,
    /// at each such step, the constant input among the candidates of every input (its bounds,
    /// the thresholds of the spec's predicates on it alone, and the midpoints between
    /// consecutive ones) whose predicted trajectory the monitor scores best: first every
    /// requirement that reads only inputs satisfied, then every requirement satisfied, then
    /// the largest robustness.
    pub safe_input: Option<Vec<f64>>,
    /// Hosts a streaming monitor ([`crate::monitor::Online`]) of every requirement on the
    /// measured signals: the measured outputs and states, the applied inputs and the realised
    /// disturbances. Each [`crate::Decision::verdicts`] then holds the verdicts that became
    /// decided with the last completed sample, and [`crate::Mpc::finish_monitor`] closes the
    /// run, so that a deployed controller reports the plant-side verdict as it goes, in
    /// memory bounded by the formulas' horizons. Off by default (it costs a push per sample).
    pub monitor: bool,
    /// Wall-clock seconds a [`crate::Mpc::plan`] call may take before its decision carries a
    /// [`crate::mpc::StepOverrun`] warning ([`crate::Decision::overrun`]). `None` (the
    /// default) is the spec's sampling period: a plan that takes longer delivers its input
    /// after the sample it was planned for. A smaller budget leaves room for the rest of the
    /// user's loop (measuring, actuating).
    pub step_time_budget_s: Option<f64>,
}

/// A per-step deadline of [`MpcSettings::deadline`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Deadline {
    /// Wall-clock seconds from the start of [`crate::Mpc::plan`] (e.g. `0.05`): branch and
    /// bound stops at it, and HiGHS (the fallback of branch and bound, or the backend) gets
    /// what is left as its time limit.
    Seconds(f64),
    /// A budget of convex relaxations (branch-and-bound nodes, start and polish solves) over
    /// all phases of a step (the problem, and the softened problem if infeasible). Machine
    /// independent, so a test of what a deadline does is deterministic. HiGHS is not called
    /// under this budget (it has no such limit): backend `highs` with this deadline applies
    /// a fallback at every step.
    Relaxations(usize),
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            horizon: 10,
            end_s: None,
            cost: CostSettings::default(),
            policy: InfeasibilityPolicy::Soften,
            margin: 0.0,
            margin_growth: 0.0,
            margin_per_depth: Vec::new(),
            input_limits: Vec::new(),
            rate_limits: Vec::new(),
            solver: SolverSettings::default(),
            deadline: None,
            safe_input: None,
            monitor: false,
            step_time_budget_s: None,
        }
    }
}

/// Bounds `lo <= input <= hi` of one input, in its declared unit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputLimit {
    /// The input's name in the spec.
    pub input: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

/// The largest move `|u(k) - u(k-1)|` of one input per sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateLimit {
    /// The input's name in the spec.
    pub input: String,
    /// The largest move per sample, in the input's unit (positive).
    pub max: f64,
}

/// The cost `sum_i sum_o q_o (y_o(k+i+1) - r_o)^2 + sum_i sum_u r_u u(k+i)^2` (or its l1
/// form) over the horizon.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CostSettings {
    /// Squares solved exactly, or absolute values.
    pub kind: CostKind,
    /// Relative tolerance of the exact cost: the plan's true J is within this fraction (of
    /// `max(1, J)`) of a proven lower bound.
    pub exact_tolerance: Tolerance,
    /// Output (or state) tracking terms.
    pub outputs: Vec<OutputCost>,
    /// Input effort terms.
    pub inputs: Vec<InputCost>,
    /// Input rate terms (do-mpc's `rterm`): `weight * (u(k+i) - u(k+i-1))^2` (or its l1
    /// form) at every planned sample, `u(k-1)` being the input applied at the previous
    /// sample (no term for the first planned input before any sample was applied).
    pub rates: Vec<InputCost>,
    /// Time-varying references of tracked outputs (do-mpc's `tvp` for a setpoint): each
    /// replaces the constant [`OutputCost::reference`] of its signal's tracking term.
    pub reference_schedules: Vec<ReferenceSchedule>,
}

/// The reference of one tracked output at every sample of a run: the tracking term of
/// `signal` compares the prediction of sample `k` with `values[k]` (`k` counted from the
/// run's sample 0), and with the last value after the end of the list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSchedule {
    /// A signal with an [`OutputCost`] term.
    pub signal: String,
    /// One reference per sample, in the signal's unit (at least one).
    pub values: Vec<f64>,
}

impl ReferenceSchedule {
    /// The reference at sample `k`: `values[k]`, the last value after the end.
    pub fn at(&self, k: u32) -> Option<f64> {
        let k = usize::try_from(k).unwrap_or(usize::MAX);
        self.values.get(k).or(self.values.last()).copied()
    }
}

/// The exact cost's relative tolerance, [`DEFAULT_EXACT_TOLERANCE`] by default (a bare
/// number in a file).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Tolerance(pub f64);

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance(DEFAULT_EXACT_TOLERANCE)
    }
}

impl CostSettings {
    /// The quadratic cost with tracking terms `(signal, weight, reference)` and effort terms
    /// `(input, weight)`.
    pub fn quadratic(outputs: &[(&str, f64, f64)], inputs: &[(&str, f64)]) -> Self {
        CostSettings {
            kind: CostKind::Exact,
            exact_tolerance: Tolerance::default(),
            outputs: outputs
                .iter()
                .map(|&(s, weight, reference)| OutputCost {
                    signal: s.to_owned(),
                    weight,
                    reference,
                })
                .collect(),
            inputs: inputs
                .iter()
                .map(|&(s, weight)| InputCost {
                    input: s.to_owned(),
                    weight,
                })
                .collect(),
            rates: Vec::new(),
            reference_schedules: Vec::new(),
        }
    }
}

/// `weight * (signal - reference)^2` at every predicted sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputCost {
    /// A spec `output` or `state`.
    pub signal: String,
    /// `Q`.
    pub weight: f64,
    /// The reference, in the signal's unit.
    pub reference: f64,
}

/// `weight * input^2` at every planned sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputCost {
    /// A spec `input`.
    pub input: String,
    /// `R`.
    pub weight: f64,
}

/// MILP solver settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolverSettings {
    /// Wall-clock limit of one MILP solve, seconds.
    pub time_limit_s: f64,
    /// Relative MIP gap at which the step's search may stop: HiGHS's `mip_rel_gap`, and branch
    /// and bound prunes at the larger of it and the exact cost's tolerance
    /// ([`CostSettings::exact_tolerance`]). The default is below that tolerance, so only a
    /// larger gap (`1e-2`) changes what branch and bound does.
    pub mip_gap: f64,
    /// Nodes branch and bound may explore in one solve before it gives up and HiGHS decides
    /// ([`crate::milp::DEFAULT_MAX_NODES`] by default). A deterministic cap on a step's
    /// search besides [`MpcSettings::deadline`].
    #[serde(skip_serializing_if = "is_default_max_nodes")]
    pub max_nodes: usize,
    /// What solves the step problems.
    pub backend: SolverBackend,
    /// Seed each step's branch and bound with the previous plan's binaries (matched by
    /// column name: node and absolute sample), i.e. the shifted plan's, as a first incumbent.
    /// Off by default; its effect is measured in `benches/mpc.rs` (`docs/experiments.md`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub warm_start: bool,
    /// What solves branch and bound's QP relaxations (by default the dense dual active-set
    /// solver, which warm-starts each node from its parent, for steps small enough, and
    /// Clarabel for the rest; `docs/benchmarks.md`).
    #[serde(skip_serializing_if = "is_default")]
    pub relaxations: crate::milp::QpSolver,
    /// Which fractional binary a branch-and-bound node branches on.
    #[serde(skip_serializing_if = "is_default")]
    pub branching: crate::milp::Branching,
    /// Keep each step's mixed-integer QP in dense form in its decision
    /// ([`crate::Decision::problem`]), for other solvers (`stlc mpc --emit-steps`). Off by
    /// default: a copy of the dense matrices per step.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub record_problems: bool,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            time_limit_s: 10.0,
            mip_gap: 1e-9,
            max_nodes: crate::milp::DEFAULT_MAX_NODES,
            backend: SolverBackend::default(),
            warm_start: false,
            relaxations: crate::milp::QpSolver::default(),
            branching: crate::milp::Branching::default(),
            record_problems: false,
        }
    }
}

/// Whether `v` is its type's default (left out of printed configurations).
fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// Whether `n` is the default node limit (left out of printed configurations).
fn is_default_max_nodes(n: &usize) -> bool {
    *n == crate::milp::DEFAULT_MAX_NODES
}

/// What solves a step's problem (the spec's MILP plus the cost). Both give the same optimum
/// (the exact cost to its tolerance); they differ in speed (`docs/experiments.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SolverBackend {
    /// Branch and bound over the binaries with convex relaxations solved by Clarabel (QPs for
    /// the exact cost, which keeps its squares; LPs for l1 and the softened phase 1). Falls
    /// back to HiGHS if the search hits its node limit or a relaxation fails.
    #[default]
    BranchAndBound,
    /// HiGHS MILPs; the exact cost by outer approximation (tangent cuts of the squares added
    /// until the epigraph matches).
    Highs,
    /// DAQP's branch and bound (`milp::daqp`, its C sources vendored) for the exact quadratic
    /// cost; the l1 cost and the softened phase 1 (linear objectives) take
    /// [`SolverBackend::BranchAndBound`]'s path, and so does a step DAQP does not decide (an
    /// infeasible one, which that search confirms, or one DAQP declines or fails on). A
    /// [`Deadline::Seconds`] is DAQP's own time limit (its search checks the clock every 32
    /// nodes); a [`Deadline::Relaxations`] budget or a [`SolverSettings::max_nodes`] other than
    /// the default cannot be counted by DAQP, so such a step takes the branch-and-bound path
    /// whole (`docs/benchmarks.md`, "Sixth slice").
    // The same for `--help`, in the command line's words: its flags, not the settings' types.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "DAQP's branch and bound (its C sources built in) for the exact quadratic cost. The l1 cost and the softened phase 1 (linear objectives) take `branch-and-bound`, and so does a step DAQP does not decide (an infeasible one, which that search confirms, or one DAQP declines or fails on). `--deadline` is DAQP's own time limit (its search checks the clock every 32 nodes); with `--relaxation-budget`, or a `--max-nodes` other than the default, which DAQP cannot count, a step takes `branch-and-bound` whole (docs/benchmarks.md, \"Sixth slice\")"
        )
    )]
    Daqp,
}

/// The cost function of the MPC.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum CostKind {
    /// The sum of weighted squares, exact to the tolerance (HiGHS has no MIQP: with `--backend
    /// highs` the squares are met by tangent cuts).
    #[default]
    Exact,
    /// The sum of weighted absolute values: one LP-representable MILP, no cut rounds.
    L1,
}

/// What the controller does when a step's MILP is infeasible.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum InfeasibilityPolicy {
    /// Report the step as infeasible, with no input (the caller decides what to apply).
    Stop,
    /// Minimise the largest violation of the output predicates, then the cost, and plan.
    Soften,
}

#[cfg(test)]
mod tests {
    use super::{CostSettings, InputCost, InputLimit, MpcSettings, OutputCost};

    #[test]
    fn an_empty_table_is_the_default_and_lists_name_their_signals() {
        let empty: MpcSettings = toml::from_str("").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(empty, MpcSettings::default());
        let text = r#"
            horizon = 12
            input_limits = [{ input = "u", lo = 0.0, hi = 26.5 }]
            [cost]
            outputs = [{ signal = "y", weight = 1.0, reference = 40.0 }]
            inputs = [{ input = "u", weight = 10.0 }]
        "#;
        let s: MpcSettings = toml::from_str(text).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.horizon, 12);
        assert_eq!(
            s.input_limits,
            [InputLimit {
                input: "u".to_owned(),
                lo: 0.0,
                hi: 26.5
            }]
        );
        assert_eq!(
            s.cost,
            CostSettings {
                outputs: vec![OutputCost {
                    signal: "y".to_owned(),
                    weight: 1.0,
                    reference: 40.0
                }],
                inputs: vec![InputCost {
                    input: "u".to_owned(),
                    weight: 10.0
                }],
                ..CostSettings::default()
            }
        );
        // Written and read back, the settings are the same.
        let json = serde_json::to_string(&s).unwrap_or_else(|e| panic!("{e}"));
        let back: MpcSettings = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, s);
        // A misspelt key is refused rather than ignored.
        assert!(toml::from_str::<MpcSettings>("horizn = 3").is_err());
    }
}
