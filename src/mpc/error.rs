//! The errors of the controller core: settings, binding, measurements, and solver failures.
//!
//! Infeasibility of a step is *not* an error: it is a [`super::StepStatus`] of the
//! [`super::Decision`]. These are the failures that stop a controller from being built or a
//! step from being planned; each keeps its cause.

use miette::Diagnostic;
use thiserror::Error;

use crate::ir::LowerError;
use crate::koopman::KoopmanError;
use crate::milp::{BackendError, EncodeError, SolveStatus};
use crate::span::Span;

/// Everything that can stop [`super::Mpc::new`] or [`super::Mpc::plan`].
#[derive(Debug, Error, Diagnostic)]
pub enum MpcError {
    /// The hosted monitor ([`super::MpcSettings::monitor`]) could not be built or fed.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Monitor {
        /// The monitor's error.
        source: crate::monitor::MonitorError,
    },

    /// A setting outside its domain.
    #[error("invalid value of `{key}`: {reason}")]
    #[diagnostic(code(stlc::mpc::setting))]
    Setting {
        /// The setting (dotted, as in an experiment config).
        key: &'static str,
        /// What is required.
        reason: &'static str,
    },

    /// A spec signal that the model does not have, or has in another unit.
    #[error("signal `{name}` {problem}")]
    #[diagnostic(code(stlc::mpc::binding))]
    Binding {
        /// Spec signal name.
        name: String,
        /// What does not match, lowercase.
        problem: String,
        /// How to fix it.
        #[help]
        help: String,
        /// The declaration in the spec.
        #[label("declared here")]
        at: Span,
    },

    /// The spec declares no `input` signal: there is nothing to decide.
    #[error("the spec declares no input signal")]
    #[diagnostic(
        code(stlc::mpc::no_input),
        help("declare the decision variable, e.g. `input u : kW in [0, 26.5];`")
    )]
    NoInput,

    /// A model input the spec does not declare: the controller would not know its value.
    #[error("the model's input `{name}` is not an input of the spec")]
    #[diagnostic(
        code(stlc::mpc::undeclared_model_input),
        help("declare it in the spec, e.g. `input {name} : <unit> in [lo, hi];`")
    )]
    UndeclaredModelInput {
        /// The model input's name.
        name: String,
    },

    /// An input with neither a declared range nor a limit in the settings.
    #[error("input `{name}` has no bounds")]
    #[diagnostic(
        code(stlc::mpc::unbounded_input),
        help("declare a range, e.g. `input {name} : kW in [0, 10];`")
    )]
    UnboundedInput {
        /// The input.
        name: String,
        /// Its declaration.
        #[label("declared here")]
        at: Span,
    },

    /// A cost term on a signal that is not a spec input, output or state.
    #[error("the cost names `{name}`, which is not {what} of the spec")]
    #[diagnostic(code(stlc::mpc::cost_signal))]
    CostSignal {
        /// The name in the settings.
        name: String,
        /// `an input` or `an output or state`.
        what: &'static str,
    },

    /// A setting on an input (a rate limit) names something that is not a spec input.
    #[error("`{key}` names `{name}`, which is not an input of the spec")]
    #[diagnostic(
        code(stlc::mpc::unknown_input),
        help("name one of the spec's `input` signals")
    )]
    UnknownInput {
        /// The setting.
        key: &'static str,
        /// The name given.
        name: String,
    },

    /// The spec's period differs from the model's sampling period.
    #[error("the spec's period is {spec_s} s but the model samples every {model_s} s")]
    #[diagnostic(
        code(stlc::mpc::period_mismatch),
        help("fit or sample the model with the spec's period, or change `period` in the spec")
    )]
    PeriodMismatch {
        /// `period` of the spec.
        spec_s: f64,
        /// Period of the model.
        model_s: f64,
    },

    /// The run end is not a whole number of periods.
    #[error("the end time {end_s} s is not a positive multiple of the period {period_s} s")]
    #[diagnostic(code(stlc::mpc::end_not_multiple))]
    EndNotMultiple {
        /// Requested end.
        end_s: f64,
        /// Spec period.
        period_s: f64,
    },

    /// A setting beyond what a controller can be built for in bounded memory and time.
    #[error("`{key}` gives {given} {what}, more than the {max} a controller may have")]
    #[diagnostic(
        code(stlc::mpc::too_large),
        help("the limit is `stlc::mpc::{constant}`; {hint}")
    )]
    TooLarge {
        /// The setting (dotted, as in an experiment config).
        key: &'static str,
        /// The value given, in the unit of `what`.
        given: u64,
        /// The limit.
        max: u64,
        /// What is counted (`samples`).
        what: &'static str,
        /// The name of the limit's constant.
        constant: &'static str,
        /// How to stay within it.
        hint: &'static str,
    },

    /// A requirement mentions `end` but the controller is open-ended.
    #[error("requirement `{requirement}` mentions `end`, but the controller has no end time")]
    #[diagnostic(
        code(stlc::mpc::end_required),
        help(
            "set an end time (`MpcSettings::end_s`, `mpc.end_s` in a config), or give the window a fixed upper bound"
        )
    )]
    EndRequired {
        /// The requirement.
        requirement: String,
        /// Its declaration.
        #[label("uses `end`")]
        at: Span,
    },

    /// The spec could not be lowered to the IR.
    #[error("cannot lower the spec")]
    #[diagnostic(code(stlc::mpc::lower))]
    Lower {
        /// The lowering error.
        #[source]
        #[diagnostic_source]
        source: LowerError,
    },

    /// `plan` was called for another sample than the next one.
    #[error("plan was called for sample {found}, but the next sample is {expected}")]
    #[diagnostic(
        code(stlc::mpc::sample_order),
        help("call `plan` once per sample, in order, starting at 0")
    )]
    SampleOrder {
        /// The next sample.
        expected: u32,
        /// The sample given.
        found: u32,
    },

    /// `plan` was called at or after the end of the run.
    #[error("sample {sample} is not before the end of the run (sample {end})")]
    #[diagnostic(
        code(stlc::mpc::past_end),
        help(
            "the run's last sample is measured, not planned: take it with the controller's `finish_run`"
        )
    )]
    PastEnd {
        /// The sample given.
        sample: u32,
        /// The last sample.
        end: u32,
    },

    /// The previous sample had no plan and no applied input was given for it.
    #[error(
        "sample {sample} had no plan; say what was applied with the controller's `set_applied` first"
    )]
    #[diagnostic(code(stlc::mpc::no_applied_input))]
    NoAppliedInput {
        /// The sample without an input.
        sample: u32,
    },

    /// A vector of the wrong length (state, forecast, applied inputs).
    #[error("the {what} has {found} values, expected {expected}")]
    #[diagnostic(code(stlc::mpc::length))]
    Length {
        /// What was given.
        what: &'static str,
        /// What the model needs.
        expected: usize,
        /// What was given.
        found: usize,
    },

    /// A NaN or infinite value in a measurement or forecast.
    #[error("{what} {index} is not a finite number")]
    #[diagnostic(code(stlc::mpc::non_finite))]
    NonFinite {
        /// `state component` or `forecast of disturbance`.
        what: &'static str,
        /// Which component (0-based).
        index: usize,
    },

    /// The measured state could not be lifted (Koopman model).
    #[error("cannot lift the measured state")]
    #[diagnostic(code(stlc::mpc::lift))]
    Lift {
        /// The lifting's error.
        #[source]
        #[diagnostic_source]
        source: KoopmanError,
    },

    /// The MILP of a step could not be encoded.
    #[error("cannot encode step {step}")]
    #[diagnostic(code(stlc::mpc::encode))]
    Encode {
        /// The step.
        step: u32,
        /// The encoder's error.
        #[source]
        #[diagnostic_source]
        source: EncodeError,
    },

    /// The solver failed (not infeasibility: an error of the solver itself).
    #[error("the solver failed at step {step}")]
    #[diagnostic(code(stlc::mpc::solver))]
    Solver {
        /// The step.
        step: u32,
        /// The backend's error.
        #[source]
        #[diagnostic_source]
        source: BackendError,
    },

    /// HiGHS ended a step's solve with a status the controller does not handle.
    #[error("the solver ended step {step} with status `{status}`")]
    #[diagnostic(code(stlc::mpc::solver_status))]
    SolverStatus {
        /// The step.
        step: u32,
        /// The status.
        status: SolveStatus,
    },
}
