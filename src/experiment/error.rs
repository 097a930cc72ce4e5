//! The errors of the experiment harness: configuration, plant, predictor, the controller's
//! own, verification and output files. Each keeps its cause.

use miette::Diagnostic;
use thiserror::Error;

use crate::koopman::KoopmanError;
use crate::model::FileSyntaxError;
use crate::monitor::MonitorError;
use crate::mpc::MpcError;
use crate::plant::{PlantError, SeriesError};

/// Everything that can stop an experiment (a simulated closed loop, the sweep, a report).
#[derive(Debug, Error, Diagnostic)]
pub enum ExperimentError {
    /// The controller could not be built or could not plan a step.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Mpc(#[from] MpcError),

    /// The predictor could not be read or fitted.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Predictor(#[from] KoopmanError),

    /// `--margin auto` with a predictor file that has no validated error quantiles.
    #[error("`--margin auto` needs the predictor's error quantiles, and this predictor has none")]
    #[diagnostic(
        code(stlc::experiment::no_error_quantiles),
        help(
            "refit it with `stlc fit` (without `--no-validate`), which stores them, or give `--margin` a number"
        )
    )]
    NoErrorQuantiles,

    /// The plant (a preset name or a plant file) could not be loaded.
    #[error("cannot load the plant `{name}`")]
    #[diagnostic(code(stlc::experiment::plant_load))]
    PlantLoad {
        /// The name or path given.
        name: String,
        /// Why.
        #[source]
        source: Box<PlantError>,
    },

    /// The initial state (`--x0`, `x0` of a config) lies outside the ranges the plant file
    /// declares for its states.
    #[error(transparent)]
    #[diagnostic(transparent)]
    InitialStateRange(Box<PlantError>),

    /// The plant simulator failed during the run.
    #[error("the plant failed at step {step}")]
    #[diagnostic(code(stlc::experiment::plant))]
    Plant {
        /// Closed-loop step.
        step: usize,
        /// The simulator's error.
        #[source]
        source: Box<PlantError>,
    },

    /// A config file that cannot be read, or is not text.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Text(#[from] crate::diag::TextFileError),

    /// A config file that is not valid TOML or has a key of the wrong type.
    #[error("invalid experiment config `{path}`")]
    #[diagnostic(
        code(stlc::experiment::config_parse),
        help("see `configs/paper.toml` for every key and its default")
    )]
    ConfigParse {
        /// The file (`<text>` for text given directly).
        path: String,
        /// The parser's error with its position.
        #[source]
        #[diagnostic_source]
        error: FileSyntaxError,
    },

    /// A config value outside its domain.
    #[error("invalid value of `{key}`: {reason}")]
    #[diagnostic(code(stlc::experiment::config_value))]
    ConfigValue {
        /// Dotted key.
        key: &'static str,
        /// What is required.
        reason: &'static str,
    },

    /// A file could not be read or written.
    #[error("cannot access `{path}`")]
    #[diagnostic(code(stlc::experiment::io))]
    Io {
        /// The path.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// A CSV file could not be written.
    #[error("cannot write `{path}`")]
    #[diagnostic(code(stlc::experiment::csv))]
    Csv {
        /// The path.
        path: String,
        /// The writer's error.
        #[source]
        source: csv::Error,
    },

    /// A JSON report could not be serialised.
    #[error("cannot serialise `{path}`")]
    #[diagnostic(code(stlc::experiment::json))]
    Json {
        /// The path.
        path: String,
        /// The serialiser's error.
        #[source]
        source: serde_json::Error,
    },

    /// `x0` has the wrong number of components.
    #[error("the initial state has {found} components, the plant has {expected}")]
    #[diagnostic(
        code(stlc::experiment::initial_state),
        help("give one value for every component, or a single value for all")
    )]
    InitialStateLength {
        /// Plant state dimension.
        expected: usize,
        /// Given length.
        found: usize,
    },

    /// A linear model simulated as its own plant over a period it was not sampled at.
    #[error(
        "the model is sampled every {model_s} s but the loop steps it by {period_s} s (step {step})"
    )]
    #[diagnostic(
        code(stlc::experiment::model_period),
        help("give the model at the spec's period, or a plant file with `--plant`")
    )]
    ModelPeriod {
        /// Closed-loop step.
        step: usize,
        /// The loop's period, s.
        period_s: f64,
        /// The model's, s.
        model_s: f64,
    },

    /// A linear model simulated as its own plant left the finite numbers.
    #[error("the model diverged at step {step}: state `{state}` is not finite")]
    #[diagnostic(
        code(stlc::experiment::model_diverged),
        help(
            "the applied inputs drive an unstable model past f64's range; check the model's `a` matrix and the input ranges"
        )
    )]
    ModelDiverged {
        /// Closed-loop step.
        step: usize,
        /// The first state that is not finite.
        state: String,
    },

    /// The predictor and the plant have different states.
    #[error("the predictor has states {predictor} but the plant has {plant}")]
    #[diagnostic(
        code(stlc::experiment::state_mismatch),
        help("fit the predictor on this plant (`stlc fit --plant NAME`)")
    )]
    StateMismatch {
        /// The predictor's state names.
        predictor: String,
        /// The plant's state names.
        plant: String,
    },

    /// A state the predictor and the plant both have, in different units.
    #[error("state `{state}` is in {predictor} in the predictor but in {plant} in the plant")]
    #[diagnostic(
        code(stlc::experiment::state_unit_mismatch),
        help(
            "the controller reads the plant's numbers as the predictor's: fit the predictor on \
             this plant (`stlc fit --plant NAME`), or convert the model to the plant's units"
        )
    )]
    StateUnitMismatch {
        /// The state.
        state: String,
        /// Its unit in the predictor.
        predictor: String,
        /// Its unit in the plant.
        plant: String,
    },

    /// The monitor rejected the closed-loop trace.
    #[error("cannot verify the closed loop")]
    #[diagnostic(code(stlc::experiment::verify))]
    Verify {
        /// The monitor's error.
        #[source]
        #[diagnostic_source]
        source: MonitorError,
    },

    /// A disturbance series could not be read, or does not cover the run.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Series(#[from] SeriesError),

    /// A controller signal the simulated plant does not have (`q3` with a plant of `q1, q2`).
    #[error("the controller's {role} `{name}` is not a {role} of the plant (it has {plant})")]
    #[diagnostic(
        code(stlc::experiment::signal_mismatch),
        help("the spec, the model and the plant name their inputs and disturbances alike")
    )]
    SignalMismatch {
        /// `input` or `disturbance`.
        role: &'static str,
        /// The controller's name for it.
        name: String,
        /// The plant's signals of that role, comma-separated.
        plant: String,
    },

    /// A plant input that no controller input drives (the loop would have to invent it).
    #[error("the plant's input `{name}` is not an input of the controller (it has {controller})")]
    #[diagnostic(
        code(stlc::experiment::undriven_input),
        help("declare it as an `input` of the spec, or simulate a plant without it")
    )]
    UndrivenInput {
        /// The plant's name for it.
        name: String,
        /// The controller's inputs, comma-separated.
        controller: String,
    },

    /// A run over named signals (`stlc mpc --duration`) whose controller or plant has
    /// disturbances and no `--forecast` of them.
    #[error("the run needs a forecast of its disturbances")]
    #[diagnostic(
        code(stlc::mpc::no_forecast),
        help(
            "give `{names}` as a CSV with `--forecast FILE` (time in seconds, then a column per disturbance)"
        )
    )]
    NoForecast {
        /// The disturbances, joined by `` `, ` ``.
        names: String,
    },

    /// A run of a user's model (`--model`) with no initial state: the model's states have no
    /// paper default.
    #[error("a run of a user's model needs an initial state")]
    #[diagnostic(
        code(stlc::mpc::no_initial_state),
        help("give it with `--x0`, one value per state ({states}) or one for all")
    )]
    NoInitialState {
        /// The model's states, each in backticks, comma-separated.
        states: String,
    },

    /// A `--references` file with a time column alone: it would change no reference.
    #[error("`{path}` has no reference column")]
    #[diagnostic(
        code(stlc::mpc::reference_without_track),
        help("after the time, give one column per tracked output (`time,t1`)")
    )]
    NoReferenceColumn {
        /// The file.
        path: String,
    },

    /// A `--references` column that names no tracked output.
    #[error("`{path}` has a reference column `{column}`, which is not a tracked output")]
    #[diagnostic(
        code(stlc::mpc::reference_without_track),
        help("give `{column}` a tracking term (`--track {column}=REF[:W]`), or drop its column")
    )]
    UntrackedReference {
        /// The file.
        path: String,
        /// The column.
        column: String,
    },

    /// A `--references` file that cannot be read as text.
    #[error(transparent)]
    #[diagnostic(transparent)]
    ReferenceFile(crate::diag::TextFileError),

    /// The controller's linear model file (`--model`, or a model given as the plant).
    #[error(transparent)]
    #[diagnostic(transparent)]
    Model(Box<crate::model::ModelError>),
}

impl ExperimentError {
    /// Whether a file could not be read or written (exit code 2), rather than read and
    /// rejected (exit code 1).
    pub fn is_io(&self) -> bool {
        match self {
            ExperimentError::Io { .. } | ExperimentError::Csv { .. } => true,
            ExperimentError::Text(e) => e.is_io(),
            ExperimentError::Predictor(e) => e.is_io(),
            // A `--plant` that is neither a preset nor an existing file is a usage error.
            ExperimentError::PlantLoad { source, .. } => {
                source.is_io() || matches!(**source, PlantError::UnknownPreset { .. })
            }
            ExperimentError::Series(e) => e.is_io(),
            // Like `--x0 NaN`: a value the user gave that cannot be used at all.
            ExperimentError::InitialStateRange(_) => true,
            ExperimentError::Model(e) => e.is_io(),
            // A flag the run needs and was not given, or a file of the wrong shape for it.
            ExperimentError::NoForecast { .. }
            | ExperimentError::NoInitialState { .. }
            | ExperimentError::NoReferenceColumn { .. }
            | ExperimentError::UntrackedReference { .. }
            | ExperimentError::ReferenceFile(_) => true,
            _ => false,
        }
    }
}
