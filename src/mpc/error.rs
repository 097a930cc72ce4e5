//! The errors of the MPC runner: configuration, binding, prediction, solver and output problems.
//!
//! Infeasibility of a step is *not* an error: it is a [`super::Termination`] or, with the
//! `soften` policy, a recorded event. These are the failures that stop a run from starting or
//! from going on.

use miette::Diagnostic;
use thiserror::Error;

use crate::span::Span;

/// Everything that can stop an MPC run or the sweep.
#[derive(Debug, Error, Diagnostic)]
pub enum MpcError {
    /// A config file that is not valid TOML or has a key of the wrong type.
    #[error("invalid experiment config: {message}")]
    #[diagnostic(
        code(stlc::mpc::config_parse),
        help("see `configs/paper.toml` for every key and its default")
    )]
    ConfigParse {
        /// The TOML parser's message.
        message: String,
        /// Byte range in the config text, where known.
        span: Option<std::ops::Range<usize>>,
    },

    /// A config value outside its domain.
    #[error("invalid value of `{key}`: {reason}")]
    #[diagnostic(code(stlc::mpc::config_value))]
    ConfigValue {
        /// Dotted key.
        key: &'static str,
        /// What is required.
        reason: &'static str,
    },

    /// A file could not be read or written.
    #[error("cannot access `{path}`: {message}")]
    #[diagnostic(code(stlc::mpc::io))]
    Io {
        /// The path.
        path: String,
        /// The operating system's message.
        message: String,
    },

    /// `x0` has the wrong number of components.
    #[error("the initial state has {found} components, the plant has {expected}")]
    #[diagnostic(
        code(stlc::mpc::initial_state),
        help("give one value for every component, or a single value for all")
    )]
    InitialStateLength {
        /// Plant state dimension.
        expected: usize,
        /// Given length.
        found: usize,
    },

    /// A spec signal that the plant or predictor does not have, or has in another unit.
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

    /// The predictor and the plant have different states.
    #[error("the predictor has states {predictor} but the plant has {plant}")]
    #[diagnostic(
        code(stlc::mpc::state_mismatch),
        help("fit the predictor on this plant (`stlc fit --plant NAME`)")
    )]
    StateMismatch {
        /// The predictor's state names.
        predictor: String,
        /// The plant's state names.
        plant: String,
    },

    /// The spec's period differs from the predictor's sampling period.
    #[error("the spec's period is {spec_s} s but the predictor samples every {predictor_s} s")]
    #[diagnostic(
        code(stlc::mpc::period_mismatch),
        help("fit the predictor with the spec's period, or change `period` in the spec")
    )]
    PeriodMismatch {
        /// `period` of the spec.
        spec_s: f64,
        /// Period of the predictor.
        predictor_s: f64,
    },

    /// The run end is not a whole number of periods.
    #[error("the end time {end_s} s is not a multiple of the period {period_s} s")]
    #[diagnostic(code(stlc::mpc::end_not_multiple))]
    EndNotMultiple {
        /// Requested end.
        end_s: f64,
        /// Spec period.
        period_s: f64,
    },

    /// The spec could not be lowered to the IR.
    #[error("cannot lower the spec: {message}")]
    #[diagnostic(code(stlc::mpc::lower))]
    Lower {
        /// The lowering error, rendered.
        message: String,
    },

    /// The MILP could not be encoded.
    #[error("cannot encode step {step}: {message}")]
    #[diagnostic(code(stlc::mpc::encode))]
    Encode {
        /// Closed-loop step.
        step: usize,
        /// The encoder's error, rendered.
        message: String,
    },

    /// HiGHS failed (not infeasibility: an error of the solver itself).
    #[error("the solver failed at step {step}: {message}")]
    #[diagnostic(code(stlc::mpc::solver))]
    Solver {
        /// Closed-loop step.
        step: usize,
        /// The backend's error, rendered.
        message: String,
    },

    /// The outer approximation of the quadratic cost did not reach its tolerance.
    #[error(
        "the exact cost did not converge at step {step} after {rounds} cut rounds (gap {gap:e})"
    )]
    #[diagnostic(
        code(stlc::mpc::cost_not_converged),
        help("raise `mpc.exact_tolerance`, or use `--cost l1`")
    )]
    CostNotConverged {
        /// Closed-loop step.
        step: usize,
        /// Rounds done.
        rounds: usize,
        /// Relative gap left.
        gap: f64,
    },

    /// The plant simulator failed.
    #[error("the plant failed at step {step}: {message}")]
    #[diagnostic(code(stlc::mpc::plant))]
    Plant {
        /// Closed-loop step.
        step: usize,
        /// The plant's error, rendered.
        message: String,
    },

    /// The predictor could not be loaded, fitted or used.
    #[error("predictor problem: {message}")]
    #[diagnostic(code(stlc::mpc::predictor))]
    Predictor {
        /// The predictor's error, rendered.
        message: String,
    },

    /// The monitor rejected the closed-loop trace.
    #[error("cannot verify the closed loop: {message}")]
    #[diagnostic(code(stlc::mpc::verify))]
    Verify {
        /// The monitor's error, rendered.
        message: String,
    },
}
