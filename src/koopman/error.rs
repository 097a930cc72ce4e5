//! The one error type of the `koopman` pass: dictionaries, data files, regression and
//! predictor files.

use miette::Diagnostic;
use thiserror::Error;

use crate::model::{FileSyntaxError, ModelError};
use crate::plant::PlantError;

/// Which least-squares problem of the EDMD fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Regression {
    /// `[A, b_u, b_d] = X'_lift pinv([X_lift; u; w])`.
    Dynamics,
    /// `C = X pinv(X_lift)`.
    Output,
}

impl std::fmt::Display for Regression {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Regression::Dynamics => "[X_lift; u; w]",
            Regression::Output => "X_lift",
        })
    }
}

/// Everything that can go wrong when fitting, reading or using a predictor.
#[derive(Debug, Error, Diagnostic)]
pub enum KoopmanError {
    /// Episode design, logs, multi-signal data.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Data(#[from] DataError),

    /// The plant failed while generating data or validating.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Plant(#[from] PlantError),

    /// A predictor or dictionary file is not text (a binary file given as one).
    #[error(transparent)]
    #[diagnostic(transparent)]
    Text(crate::diag::TextFileError),

    /// A file could not be read or written.
    #[error("cannot access `{path}`")]
    #[diagnostic(code(stlc::koopman::io))]
    Io {
        /// The path.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },

    /// The CSV reader failed (bad quoting, invalid UTF-8).
    #[error("cannot read CSV file `{path}`")]
    #[diagnostic(code(stlc::koopman::csv))]
    Csv {
        /// The path.
        path: String,
        /// The reader's error.
        #[source]
        source: csv::Error,
    },

    /// A data file whose header is not the expected one.
    #[error("unexpected header in `{path}`: `{got}`")]
    #[diagnostic(
        code(stlc::koopman::csv_header),
        help("the header must be `{expected}` (the bracketed last column is optional)")
    )]
    CsvHeader {
        /// The path.
        path: String,
        /// The expected header.
        expected: String,
        /// The header found.
        got: String,
    },

    /// A row with the wrong number of fields.
    #[error("line {line} of `{path}` has {got} fields, expected {expected}")]
    #[diagnostic(
        code(stlc::koopman::csv_columns),
        help("every row must have as many fields as the header")
    )]
    CsvColumns {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// Fields expected (from the header).
        expected: usize,
        /// Fields found.
        got: usize,
    },

    /// A field that is not a number.
    #[error("line {line} of `{path}`, column `{column}`: `{text}` is not a number")]
    #[diagnostic(code(stlc::koopman::csv_value))]
    CsvValue {
        /// The path.
        path: String,
        /// 1-based line number.
        line: u64,
        /// The column's name.
        column: String,
        /// The field's text.
        text: String,
    },

    /// A NaN or infinite number in data.
    #[error("line {line} of `{path}`, column `{column}`: value is not finite")]
    #[diagnostic(
        code(stlc::koopman::non_finite),
        help("remove or repair the rows with NaN or infinite values")
    )]
    NonFinite {
        /// The path (or `<generated>`).
        path: String,
        /// 1-based line number.
        line: u64,
        /// The column's name.
        column: String,
    },

    /// Fewer transitions than unknowns per row of the regression.
    #[error("{got} transitions are too few to fit {need} unknowns per row")]
    #[diagnostic(
        code(stlc::koopman::too_few_samples),
        help("give at least {need} transitions (the paper uses 10 000)")
    )]
    TooFewSamples {
        /// Transitions given.
        got: usize,
        /// Unknowns per row.
        need: usize,
    },

    /// More transitions requested than a fit may generate.
    #[error("{got} transitions are more than the {max} a generated data set may have")]
    #[diagnostic(
        code(stlc::koopman::too_many_samples),
        help("ask for at most {max} samples (the paper uses 10 000)")
    )]
    TooManySamples {
        /// Transitions requested.
        got: usize,
        /// The limit, [`crate::koopman::MAX_SAMPLES`].
        max: usize,
    },

    /// The regression matrix has lower rank than its number of rows: the data cannot tell the
    /// observables (or the inputs, or the disturbances) apart.
    #[error(
        "the data matrix {matrix} is singular: rank {rank} of {expected} (tolerance {tolerance:.2e})"
    )]
    #[diagnostic(
        code(stlc::koopman::rank_deficient),
        help(
            "the direction the data do not determine is mostly the row `{suspect}`; vary the states and the inputs more, or drop observables that are functions of others"
        )
    )]
    RankDeficient {
        /// Which regression.
        matrix: Regression,
        /// Numerical rank.
        rank: usize,
        /// Rows (full rank).
        expected: usize,
        /// The rank tolerance on the singular values.
        tolerance: f64,
        /// The row (observable, input or disturbance) with the largest weight in the
        /// singular vector of the smallest singular value (or the first all-zero row).
        suspect: String,
    },

    /// The SVD did not converge.
    #[error("the singular value decomposition of {matrix} did not converge")]
    #[diagnostic(code(stlc::koopman::svd))]
    Svd {
        /// Which regression.
        matrix: Regression,
    },

    /// A dictionary file line that names a state the plant does not have.
    #[error("line {line} of dictionary `{path}`: `{name}` is not a state of the plant")]
    #[diagnostic(code(stlc::koopman::dictionary_state))]
    DictionaryState {
        /// The path.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The name as written.
        name: String,
        /// The closest state and the known ones.
        #[help]
        help: String,
    },

    /// `--dictionary paper` for a plant that is not the warm-water plant's six states.
    #[error(
        "the paper's dictionary is for the warm-water plant's 6 states; this plant has {states}"
    )]
    #[diagnostic(
        code(stlc::koopman::paper_dictionary),
        help(
            "choose observables for this plant: `--dictionary degree:2` (every monomial up to degree 2), `degree:N` or a dictionary file (docs/koopman.md)"
        )
    )]
    PaperDictionary {
        /// The plant's number of states.
        states: usize,
    },

    /// A dictionary file line that is not a monomial.
    #[error("line {line} of dictionary `{path}`: `{text}` is not a monomial")]
    #[diagnostic(
        code(stlc::koopman::dictionary),
        help(
            "write one monomial per line as a product of states with powers, e.g. `x3^2*x4` (known states: {states})"
        )
    )]
    DictionaryLine {
        /// The path.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
        /// The state names, comma-separated.
        states: String,
    },

    /// A `--dictionary` value that is not `paper`, `degree:N` or a readable file.
    #[error("unknown dictionary `{spec}`")]
    #[diagnostic(
        code(stlc::koopman::dictionary_spec),
        help(
            "use `paper`, `degree:N` (N from 1 to {max_degree}) or the path of a dictionary file"
        )
    )]
    DictionarySpec {
        /// The value given.
        spec: String,
        /// The largest degree accepted.
        max_degree: u32,
    },

    /// A dictionary without observables, or with a repeated one.
    #[error("the dictionary {problem}")]
    #[diagnostic(code(stlc::koopman::dictionary_invalid))]
    DictionaryInvalid {
        /// What is wrong (`is empty`, `lists `x3^2` twice`).
        problem: String,
    },

    /// A predictor file that is not valid JSON of the schema (a syntax error, a missing key,
    /// a value of the wrong type).
    #[error("invalid predictor file `{path}`")]
    #[diagnostic(
        code(stlc::koopman::json),
        help("the predictor schema is documented in docs/koopman.md")
    )]
    Json {
        /// The path.
        path: String,
        /// The parser's error with its line and column.
        #[source]
        #[diagnostic_source]
        error: FileSyntaxError,
    },

    /// A predictor could not be written as JSON.
    #[error("cannot serialise the predictor")]
    #[diagnostic(code(stlc::koopman::serialize))]
    Serialize {
        /// The serialiser's error.
        #[source]
        source: serde_json::Error,
    },

    /// A predictor file of another schema or version.
    #[error("`{path}` is predictor schema `{schema}` version {version}")]
    #[diagnostic(
        code(stlc::koopman::schema),
        help("this build reads `stlc.predictor` version 1; refit with `stlc fit`")
    )]
    Schema {
        /// The path.
        path: String,
        /// The schema found.
        schema: String,
        /// The version found.
        version: u32,
    },

    /// A predictor file that gives both or neither spelling of a list (`input` and `inputs`).
    #[error("`{path}` must give exactly one of `{single}` and `{plural}`")]
    #[diagnostic(
        code(stlc::koopman::file_fields),
        help("one input (disturbance, output) is written `{single}`, several `{plural}`")
    )]
    FileFields {
        /// The path.
        path: String,
        /// The single form (`input`).
        single: &'static str,
        /// The list form (`inputs`).
        plural: &'static str,
    },

    /// The linearized baseline of a plant with several inputs or disturbances.
    #[error(
        "the linearized baseline needs one input and one disturbance; the plant has {inputs} and {disturbances}"
    )]
    #[diagnostic(
        code(stlc::koopman::linearize_signals),
        help(
            "give every nominal input by name (`--u-nominal v1=3,v2=3`), or fit an EDMD \
             predictor (`stlc fit` without `--linearize`, e.g. `--dictionary degree:1`)"
        )
    )]
    LinearizeSignals {
        /// The plant's inputs.
        inputs: usize,
        /// The plant's disturbances.
        disturbances: usize,
    },

    /// Matrices of inconsistent sizes in a predictor.
    #[error("`{field}` in `{path}` has length {got}, expected {expected}")]
    #[diagnostic(code(stlc::koopman::shape))]
    Shape {
        /// The path.
        path: String,
        /// The field (with a row index where one row is wrong).
        field: String,
        /// The size needed.
        expected: usize,
        /// The size found.
        got: usize,
    },

    /// The predictor's matrices are not a valid linear model (a NaN, a repeated name).
    #[error(transparent)]
    #[diagnostic(transparent)]
    Model(Box<ModelError>),

    /// A state of the wrong length given to `lift`.
    #[error("state has {got} components, the predictor has {expected}")]
    #[diagnostic(code(stlc::koopman::state_length))]
    StateLength {
        /// States of the predictor.
        expected: usize,
        /// Length given.
        got: usize,
    },

    /// `--u-nominal` names that are not the plant's inputs, each once.
    ///
    /// `stlc fit --plant plants/quadruple-tank.toml --linearize --u-nominal v1=3`.
    #[error("`--u-nominal {given}` must give every input of the plant once: {expected}")]
    #[diagnostic(
        code(stlc::koopman::nominal_inputs),
        help("e.g. `--u-nominal {example}`")
    )]
    NominalInputs {
        /// What was given.
        given: String,
        /// The plant's inputs, in backticks, comma-separated.
        expected: String,
        /// A valid spelling.
        example: String,
    },

    /// Newton's method found no equilibrium for the nominal inputs of a plant with several.
    ///
    /// `stlc fit --plant p.toml --linearize --u-nominal q1=0,q2=0` where nothing drains.
    #[error("no {choice} (disturbances {disturbances}) was found")]
    #[diagnostic(
        code(stlc::koopman::no_equilibrium),
        help("choose nominal inputs the plant can be held at (`--u-nominal NAME=VALUE,..`)")
    )]
    NoEquilibrium {
        /// How the point was chosen (`equilibrium for the nominal inputs v1 = 3, v2 = 3`).
        choice: String,
        /// The disturbances, `name = value` comma-separated.
        disturbances: String,
    },

    /// The operating point's output cannot be reached by any input.
    #[error("no input gives the steady output {target} (Newton on u stopped at u = {u:.4e})")]
    #[diagnostic(
        code(stlc::koopman::operating_point),
        help(
            "the steady output hardly depends on the input here; choose a nominal input with `--u-nominal` instead"
        )
    )]
    OperatingPoint {
        /// The steady output wanted.
        target: f64,
        /// The last input tried.
        u: f64,
    },

    /// The operating point exists, but needs an input (or reaches a state) outside the
    /// plant's declared ranges: a linearization there describes nothing the plant can do.
    #[error("the operating point ({choice}) is outside the plant's ranges")]
    #[diagnostic(
        code(stlc::koopman::operating_point_range),
        help(
            "choose a steady output the plant can hold (`--y-nominal`), or a nominal input \
             within its range (`--u-nominal`)"
        )
    )]
    OperatingPointRange {
        /// How the point was chosen.
        choice: String,
        /// The range it leaves.
        #[source]
        #[diagnostic_source]
        source: crate::plant::PlantError,
    },
}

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
/// [`KoopmanError`]'s older variants only for the size of one enum; they convert into it).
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

impl KoopmanError {
    /// Whether a file could not be read or written (exit code 2), rather than read and
    /// rejected (exit code 1).
    pub fn is_io(&self) -> bool {
        match self {
            KoopmanError::Io { .. } => true,
            KoopmanError::Model(e) => e.is_io(),
            KoopmanError::Plant(e) => e.is_io(),
            _ => false,
        }
    }
}
