//! The errors of the episode design, the logs, the multi-signal data and the radial basis
//! centres ([`DataError`]), apart from [`super::KoopmanError`]'s older variants only for the
//! size of one file; they convert into it.

use miette::Diagnostic;
use thiserror::Error;

/// Where a signal without a declared range is needed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalKind {
    /// A state (initial states of episodes).
    State,
    /// An input (its excitation).
    Input,
    /// A disturbance (its value in each episode).
    Disturbance,
}

impl std::fmt::Display for SignalKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SignalKind::State => "state",
            SignalKind::Input => "input",
            SignalKind::Disturbance => "disturbance",
        })
    }
}

/// Errors of the episode design, the logs and the multi-signal data (kept apart from
/// [`super::KoopmanError`]'s older variants only for the size of one enum; they convert into it).
#[derive(Debug, Error, Diagnostic)]
pub enum DataError {
    /// A signal the excitation design needs a range for declares none.
    ///
    /// `stlc fit --plant my.toml` where `my.toml` has `[[input]] name = "q"` without `range`.
    #[error("{kind} `{name}` has no declared range")]
    #[diagnostic(
        code(stlc::koopman::no_range),
        help(
            "declare one in the plant file (`range = [lo, hi]` under the {kind} `{name}`), or pass `--range {name}=LO,HI`{extra}"
        )
    )]
    NoRange {
        /// State, input or disturbance.
        kind: SignalKind,
        /// The signal's name.
        name: String,
        /// More help (why no default was found).
        extra: String,
    },

    /// A `--range` for a name that is not a state, input or disturbance of the plant.
    #[error("`--range {name}=..`: the plant has no state, input or disturbance `{name}`")]
    #[diagnostic(
        code(stlc::koopman::unknown_signal),
        help("the plant's signals are {known}")
    )]
    UnknownSignal {
        /// The name given.
        name: String,
        /// The plant's signals, in backticks, comma-separated.
        known: String,
    },

    /// `--ridge auto` without a validation to choose by.
    ///
    /// `stlc fit --plant plants/two-zones.toml --ridge auto --no-validate`.
    #[error("`--ridge auto` chooses by the validation error, and the fit is not validated")]
    #[diagnostic(
        code(stlc::koopman::ridge_needs_validation),
        help("drop `--no-validate`, or give `--ridge` a value")
    )]
    RidgeNeedsValidation,

    /// A `--measured` name that is neither a state nor an output of the plant.
    ///
    /// `stlc fit --plant plants/van-der-pol.toml --data log.csv --measured speed`.
    #[error("`--measured {name}`: the plant has no state or output `{name}`")]
    #[diagnostic(
        code(stlc::koopman::unknown_measured),
        help("the plant's states and outputs are {known}")
    )]
    UnknownMeasured {
        /// The name given.
        name: String,
        /// The plant's states and outputs, in backticks, comma-separated.
        known: String,
    },

    /// `--measured` without a log: measured signals alone are what a log records, and the
    /// generated designs record every state.
    ///
    /// `stlc fit --plant plants/van-der-pol.toml --measured y`.
    #[error("`--measured` fits a log of the measured signals, and no `--data` is given")]
    #[diagnostic(
        code(stlc::koopman::measured_needs_data),
        help("pass the log with `--data log.csv` (columns: the measured signals and the inputs)")
    )]
    MeasuredNeedsData,

    /// An episode design with nothing to draw.
    #[error("the excitation design has {what} = 0")]
    #[diagnostic(
        code(stlc::koopman::empty_design),
        help("give `--{flag}` a positive number")
    )]
    EmptyDesign {
        /// The parameter (`episodes`).
        what: &'static str,
        /// Its flag (`episodes`).
        flag: &'static str,
    },

    /// Transitions whose lists or vectors do not match their signal names.
    #[error("transition {transition}: `{what}` has {got} values, expected {expected}")]
    #[diagnostic(
        code(stlc::koopman::data_shape),
        help("every transition needs one value per named state, input and disturbance")
    )]
    DataShape {
        /// The list (`x0`, `u`, `w`, `x1`, `episode`).
        what: &'static str,
        /// 0-based index of the first bad transition.
        transition: usize,
        /// Values expected.
        expected: usize,
        /// Values found.
        got: usize,
    },

    /// Transitions whose episode numbers go down: an episode is a run of consecutive
    /// transitions.
    #[error("transition {transition} is of episode {episode}, after one of episode {previous}")]
    #[diagnostic(
        code(stlc::koopman::episode_order),
        help("give the transitions episode by episode, each episode's in time order")
    )]
    EpisodeOrder {
        /// 0-based index of the transition.
        transition: usize,
        /// The previous transition's episode.
        previous: usize,
        /// Its episode.
        episode: usize,
    },

    /// Transitions over other signals than the predictor's (a plant mismatch).
    #[error("the data's {kind}s are `{got}`, the plant's are `{expected}`")]
    #[diagnostic(
        code(stlc::koopman::data_signals),
        help("fit with the plant the data were recorded on, or rename the data's columns")
    )]
    DataSignals {
        /// Which list.
        kind: SignalKind,
        /// The plant's names, comma-separated.
        expected: String,
        /// The data's names, comma-separated.
        got: String,
    },

    /// A log without a column for one of the signals.
    #[error("`{path}` has no column `{column}` (line 1, the header)")]
    #[diagnostic(
        code(stlc::koopman::log_missing_column),
        help(
            "a log needs one column per state, input and disturbance, named like the plant's: {expected}"
        )
    )]
    LogMissingColumn {
        /// The path.
        path: String,
        /// The missing signal.
        column: String,
        /// Every column needed, in backticks.
        expected: String,
    },

    /// A centres file whose header is not the fitted states (`stlc fit --centres`).
    #[error("`{path}` (line 1) names the columns `{got}`, not the fitted states")]
    #[diagnostic(
        code(stlc::koopman::centres_header),
        help("name each of the fitted states once, in any order: {expected}")
    )]
    CentresHeader {
        /// The path.
        path: String,
        /// The states, in backticks.
        expected: String,
        /// The header found.
        got: String,
    },

    /// A centres file with another number of centres than the dictionary's radial part.
    #[error("`{path}` has {got} centres, but the dictionary asks for {want}")]
    #[diagnostic(
        code(stlc::koopman::centres_count),
        help("give one row per centre, or write `tps:{got}` / `gauss:{got}` in the dictionary")
    )]
    CentresCount {
        /// The path.
        path: String,
        /// Rows found.
        got: usize,
        /// The count of the dictionary's `tps:K` or `gauss:K`.
        want: usize,
    },

    /// Centres given for a dictionary without radial basis functions.
    #[error("centres are given (`{path}`), but the dictionary has no radial basis functions")]
    #[diagnostic(
        code(stlc::koopman::centres_without_rbf),
        help("add `+tps:K` or `+gauss:K` to the dictionary, or leave out `--centres`")
    )]
    CentresWithoutRbf {
        /// The path.
        path: String,
    },

    /// A column named twice in a log's header.
    #[error("`{path}` names the column `{column}` twice (line 1, columns {first} and {second})")]
    #[diagnostic(code(stlc::koopman::log_duplicate_column))]
    LogDuplicateColumn {
        /// The path.
        path: String,
        /// The name.
        column: String,
        /// 1-based column of the first.
        first: usize,
        /// 1-based column of the second.
        second: usize,
    },

    /// A sample off the period grid inside an episode (a gap, a repeated or backward time).
    #[error(
        "line {line} of `{path}`, column `time`: {time} s follows {previous} s, not one period ({period_s} s) later"
    )]
    #[diagnostic(
        code(stlc::koopman::log_time_grid),
        help(
            "samples of one episode must be one period apart; where samples are missing, start a new episode (an `episode` column)"
        )
    )]
    LogTimeGrid {
        /// The path.
        path: String,
        /// 1-based line.
        line: u64,
        /// The time on this line (s).
        time: f64,
        /// The time on the previous line of the episode (s).
        previous: f64,
        /// The period (s).
        period_s: f64,
    },

    /// Fewer transitions in a file than unknowns per row of the regression.
    #[error(
        "`{path}` gives {got} transitions, too few to fit {need} unknowns per row ({observables} observables, {inputs} inputs, {disturbances} disturbances)"
    )]
    #[diagnostic(
        code(stlc::koopman::log_too_few_samples),
        help(
            "record at least {need} transitions (consecutive samples of one episode), or use fewer observables"
        )
    )]
    LogTooFewSamples {
        /// The path.
        path: String,
        /// Transitions in the file.
        got: usize,
        /// Unknowns per row.
        need: usize,
        /// Observables of the dictionary.
        observables: usize,
        /// Inputs.
        inputs: usize,
        /// Disturbances.
        disturbances: usize,
    },

    /// A negative or non-finite ridge parameter.
    #[error("the ridge parameter {lambda} is not a non-negative number")]
    #[diagnostic(
        code(stlc::koopman::bad_ridge),
        help("give `--ridge` a value >= 0 (0 is plain least squares)")
    )]
    BadRidge {
        /// The value.
        lambda: f64,
    },

    /// A plant output named like a state but not that state.
    #[error("the plant's output `{name}` has the name of a state but is not that state")]
    #[diagnostic(
        code(stlc::koopman::output_name),
        help(
            "rename the output in the plant file: a predictor's outputs are its states, then the other outputs"
        )
    )]
    OutputName {
        /// The output's name.
        name: String,
    },

    /// An input or disturbance vector of the wrong length for a prediction step.
    #[error("{kind}s have {got} values, the predictor has {expected}")]
    #[diagnostic(code(stlc::koopman::signal_length))]
    SignalLength {
        /// Inputs or disturbances.
        kind: SignalKind,
        /// Values needed.
        expected: usize,
        /// Values given.
        got: usize,
    },

    /// A delay dictionary lifted without (enough of) the recent past.
    #[error("the delay observables need the last {need} samples, {got} given")]
    #[diagnostic(
        code(stlc::koopman::history),
        help(
            "lift with the past states and inputs (`lift_with_history`); the controller cannot keep them yet"
        )
    )]
    History {
        /// Periods of past needed.
        need: usize,
        /// Periods given.
        got: usize,
    },

    /// Too few episodes to hold some out for validation.
    #[error("{episodes} episodes cannot be split into training and validation")]
    #[diagnostic(
        code(stlc::koopman::too_few_episodes),
        help(
            "give at least 2 episodes (`--episodes`, or an `episode` column), or `--no-validate`"
        )
    )]
    TooFewEpisodes {
        /// Episodes in the data.
        episodes: usize,
    },
}
