//! The one error type of the `plant` pass: loading plant files and integrating them.

use miette::{Diagnostic, NamedSource, SourceSpan};
use thiserror::Error;

/// Everything that can go wrong when loading or simulating a plant.
#[derive(Debug, Error, Diagnostic)]
pub enum PlantError {
    /// `--plant nosuch` where `nosuch` is neither a preset nor a readable file.
    #[error("unknown plant `{name}`")]
    #[diagnostic(
        code(stlc::plant::unknown_preset),
        help("use a preset ({presets}) or the path of a plant file (`.toml`)")
    )]
    UnknownPreset {
        /// The name given.
        name: String,
        /// The presets, comma-separated.
        presets: String,
    },

    /// The plant file could not be read.
    #[error("cannot read plant file `{path}`")]
    #[diagnostic(code(stlc::plant::io))]
    Io {
        /// The path given.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },

    /// The plant file is not valid TOML or does not follow the schema (docs/plant.md).
    #[error("invalid plant file: {message}")]
    #[diagnostic(
        code(stlc::plant::syntax),
        help("the plant file schema is documented in docs/plant.md")
    )]
    Syntax {
        /// The parser's explanation (from the `toml` crate).
        message: String,
        /// The file.
        #[source_code]
        src: NamedSource<String>,
        /// Where, if the parser knows.
        #[label("here")]
        at: Option<SourceSpan>,
    },

    /// A plant file whose `schema`/`version` this build does not read.
    #[error("unsupported plant file schema `{schema}` version {version}")]
    #[diagnostic(
        code(stlc::plant::schema),
        help("this build reads `schema = \"stlc.plant\"`, `version = 1`")
    )]
    Schema {
        /// The schema named in the file.
        schema: String,
        /// The version named in the file.
        version: u32,
    },

    /// `powers = { x7 = 1 }` in a plant with states `x1..x6`.
    #[error("unknown variable `{name}` in the equation of `{equation}`")]
    #[diagnostic(
        code(stlc::plant::unknown_variable),
        help("the variables are the states ({known}), the input and the disturbance")
    )]
    UnknownVariable {
        /// The unknown name.
        name: String,
        /// The state whose equation holds it (or `output`).
        equation: String,
        /// The known variable names, comma-separated.
        known: String,
    },

    /// Two `[[state]]` tables with the same name, or a state named like the input.
    #[error("variable `{name}` is declared twice")]
    #[diagnostic(
        code(stlc::plant::duplicate_variable),
        help("state, input and disturbance names must be distinct")
    )]
    DuplicateVariable {
        /// The repeated name.
        name: String,
    },

    /// A state without an `[[equation]]`, or with two.
    #[error("state `{state}` has {count} equations, expected exactly one")]
    #[diagnostic(
        code(stlc::plant::equation_count),
        help("give one `[[equation]]` with `state = \"{state}\"` for every state")
    )]
    EquationCount {
        /// The state.
        state: String,
        /// How many equations it has.
        count: usize,
    },

    /// `coefficient = nan` or an infinite coefficient.
    #[error("coefficient `{label}` in the equation of `{equation}` is not finite")]
    #[diagnostic(code(stlc::plant::non_finite_coefficient))]
    NonFiniteCoefficient {
        /// The term's label (or its position).
        label: String,
        /// The state whose equation holds it.
        equation: String,
    },

    /// `powers = { T = 40 }`: a power above [`crate::plant::MAX_POWER`].
    #[error(
        "a term in the equation of `{equation}` raises a variable to the power {power}, more than {max}"
    )]
    #[diagnostic(
        code(stlc::plant::power_too_large),
        help(
            "polynomial plant models use small powers; powers above {max} overflow for ordinary values"
        )
    )]
    PowerTooLarge {
        /// The power given.
        power: u32,
        /// The limit.
        max: u32,
        /// The state whose equation holds the term.
        equation: String,
    },

    /// A plant file with no `[[state]]`.
    #[error("the plant has no states")]
    #[diagnostic(code(stlc::plant::no_states), help("declare at least one `[[state]]`"))]
    NoStates,

    /// `step` called with a state vector of the wrong length.
    #[error("state has {got} components, the plant has {expected}")]
    #[diagnostic(code(stlc::plant::state_length))]
    StateLength {
        /// The plant's number of states.
        expected: usize,
        /// The length given.
        got: usize,
    },

    /// A NaN or infinite state, input or disturbance given to the plant.
    #[error("{what} is not finite ({value})")]
    #[diagnostic(
        code(stlc::plant::non_finite_input),
        help("states, inputs and disturbances must be finite numbers")
    )]
    NonFiniteInput {
        /// Which quantity (`x3`, `u`, `w`).
        what: String,
        /// Its value.
        value: f64,
    },

    /// A step length that is not a positive finite number of seconds.
    #[error("step length {dt_s} s is not a positive finite number")]
    #[diagnostic(code(stlc::plant::bad_step))]
    BadStep {
        /// The step length given.
        dt_s: f64,
    },

    /// A plant with more states than the integrator is instantiated for.
    #[error("the plant has {n} states, the integrator supports at most {max}")]
    #[diagnostic(code(stlc::plant::too_many_states))]
    TooManyStates {
        /// The plant's number of states.
        n: usize,
        /// The largest supported number.
        max: usize,
    },

    /// The integrator gave up (step size underflow, too many steps, singular Newton matrix).
    #[error("the integrator failed at t = {t_s} s: {reason}")]
    #[diagnostic(
        code(stlc::plant::integrator),
        help("the trajectory probably diverges; check the coefficients and the initial state")
    )]
    Integrator {
        /// Time within the step (s) where it failed.
        t_s: f64,
        /// Why.
        reason: IntegratorFailure,
    },

    /// The solution left the finite numbers.
    #[error("the state became non-finite during the step")]
    #[diagnostic(
        code(stlc::plant::diverged),
        help("the plant diverges from this state and input")
    )]
    Diverged,

    /// Newton's method for an equilibrium did not converge.
    #[error(
        "no equilibrium found for u = {u}, w = {w} (residual {residual:.2e} after {iterations} iterations)"
    )]
    #[diagnostic(
        code(stlc::plant::no_equilibrium),
        help("give a different nominal input or initial guess")
    )]
    NoEquilibrium {
        /// The input.
        u: f64,
        /// The disturbance.
        w: f64,
        /// The final residual norm (K/s).
        residual: f64,
        /// Iterations done.
        iterations: usize,
    },

    /// The Jacobian at an operating point is singular (no isolated equilibrium).
    #[error("the Jacobian is singular at the operating point")]
    #[diagnostic(code(stlc::plant::singular_jacobian))]
    SingularJacobian,

    /// The time grid of a simulation is empty or inconsistent.
    #[error("the simulation has no steps (duration {duration_s} s, period {dt_s} s)")]
    #[diagnostic(
        code(stlc::plant::empty_simulation),
        help("give a duration of at least one period")
    )]
    EmptySimulation {
        /// The duration requested.
        duration_s: f64,
        /// The period.
        dt_s: f64,
    },
}

/// Why the integrator gave up (from the `differential-equations` crate's error kinds).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratorFailure {
    /// The step size fell below its minimum.
    StepSize,
    /// The maximal number of steps was reached.
    MaxSteps,
    /// The solver reported stiffness it cannot handle.
    Stiffness,
    /// A Newton matrix could not be factorised.
    LinearAlgebra,
    /// The solver rejected its own configuration (a bug in stlc's settings).
    Configuration,
    /// Dense output was requested outside the step (a bug in stlc).
    DenseOutput,
}

impl PlantError {
    /// Whether the plant could not be read at all (a missing file, a directory): a usage
    /// error (exit 2) rather than bad content (exit 1).
    pub fn is_io(&self) -> bool {
        matches!(self, PlantError::Io { .. })
    }
}

impl std::fmt::Display for IntegratorFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            IntegratorFailure::StepSize => "step size underflow",
            IntegratorFailure::MaxSteps => "too many steps",
            IntegratorFailure::Stiffness => "stiffness detected",
            IntegratorFailure::LinearAlgebra => "singular Newton matrix",
            IntegratorFailure::Configuration => "invalid solver configuration",
            IntegratorFailure::DenseOutput => "dense output outside the step",
        })
    }
}
