//! The one error type of the `koopman` pass: dictionaries, data files, regression and
//! predictor files.

use miette::Diagnostic;
use thiserror::Error;

use crate::model::{FileSyntaxError, ModelError};
use crate::plant::PlantError;

pub use super::data_error::{DataError, SignalKind};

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

    /// The transition CSV format of earlier versions read for a plant it cannot describe:
    /// it has one input column and at most one disturbance column.
    #[error(
        "`{path}` is in the transition format of one input and at most one disturbance; the plant has {inputs} inputs and {disturbances} disturbances"
    )]
    #[diagnostic(
        code(stlc::koopman::transition_signals),
        help(
            "write the data as a log with a `t` column and one column per signal by name \
             (docs/fit.md)"
        )
    )]
    TransitionSignals {
        /// The file.
        path: String,
        /// The plant's inputs.
        inputs: usize,
        /// The plant's disturbances.
        disturbances: usize,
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
        /// singular vector of the smallest singular value.
        suspect: String,
    },

    /// A row of the regression matrix is zero in every transition (an input or disturbance
    /// that never moved from 0, or an observable that vanishes on the data): no data could
    /// determine its coefficients, whatever the others do.
    #[error("the row `{row}` of the data matrix {matrix} is zero in every transition")]
    #[diagnostic(
        code(stlc::koopman::zero_row),
        help(
            "record `{row}` varying: no fit can tell what it does from data where it stays 0. A disturbance that is not recorded can be left out of the log (its effect then goes into the dynamics); an observable that is zero on the data can be dropped from the dictionary"
        )
    )]
    ZeroRow {
        /// Which regression.
        matrix: Regression,
        /// The row (observable, input or disturbance).
        row: String,
    },

    /// A row of the regression matrix overflows: its values, or the sum of their squares,
    /// are beyond a 64-bit float (a high power of large data).
    #[error(
        "the row `{row}` of the data matrix {matrix} overflows: its sum of squares over the transitions is not finite"
    )]
    #[diagnostic(
        code(stlc::koopman::row_overflow),
        help(
            "express the signals in units where they are of order 1 to 1000, or lower the degree of the observables"
        )
    )]
    RowOverflow {
        /// Which regression.
        matrix: Regression,
        /// The row (observable, input or disturbance).
        row: String,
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

    /// An operating point chosen by its steady output (`--y-nominal`) on a plant with several
    /// outputs (or none), where the output is not named.
    #[error(
        "an operating point by its steady output needs a plant with one output; the plant has {outputs}"
    )]
    #[diagnostic(
        code(stlc::koopman::operating_outputs),
        help("give the nominal input instead (`--u-nominal`)")
    )]
    OperatingOutputs {
        /// The plant's outputs.
        outputs: usize,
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
