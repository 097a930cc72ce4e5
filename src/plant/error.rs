//! The one error type of the `plant` pass: loading plant files and integrating them.

use miette::{Diagnostic, NamedSource, SourceSpan};
use thiserror::Error;

pub use super::expr::{DomainFault, ExprError};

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

    /// The plant file is not text (a binary file given as a plant).
    #[error(transparent)]
    #[diagnostic(transparent)]
    Text(crate::diag::TextFileError),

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

    /// `[matrices]` in a polynomial plant file, `[[equation]]` in an LTI one, or output
    /// `coefficients` beside a `C` matrix.
    #[error("`{key}` does not belong in a plant file of form `{form}`")]
    #[diagnostic(
        code(stlc::plant::form_mismatch),
        help(
            "a polynomial plant gives `[[equation]]` and output `coefficients`; an LTI plant (`form = \"lti\"`) gives `[matrices]` with `A`, `B`, `C` (and optionally `E`, `D`)"
        )
    )]
    FormMismatch {
        /// The key that does not belong.
        key: &'static str,
        /// The file's form.
        form: &'static str,
        /// The file.
        #[source_code]
        src: NamedSource<String>,
        /// Where the key is.
        #[label("not read in this form")]
        at: SourceSpan,
    },

    /// A plant file without the key its form needs (`[matrices]` for `form = "lti"`).
    #[error("plant file `{file}` is of form `{form}` and needs `{key}`")]
    #[diagnostic(
        code(stlc::plant::missing_key),
        help("the plant file schema is documented in docs/plant.md")
    )]
    MissingKey {
        /// The file's name.
        file: String,
        /// The missing key.
        key: &'static str,
        /// The file's form.
        form: &'static str,
    },

    /// `B = [[1.0], [0.0]]` in an LTI plant with three states.
    #[error("matrix `{key}` has {got} rows, expected {expected}")]
    #[diagnostic(
        code(stlc::plant::matrix_shape),
        help("`A` and `B` and `E` have one row per state, `C` and `D` one per output")
    )]
    MatrixRows {
        /// `A`, `B`, `E`, `C` or `D`.
        key: &'static str,
        /// Rows the declarations imply.
        expected: usize,
        /// Rows given.
        got: usize,
        /// The file.
        #[source_code]
        src: NamedSource<String>,
        /// The matrix.
        #[label("this matrix")]
        at: SourceSpan,
    },

    /// `A = [[-1.0, 0.5], [0.5]]` in an LTI plant with two states.
    #[error("row {row} of matrix `{key}` has {got} entries, expected {expected}")]
    #[diagnostic(
        code(stlc::plant::matrix_shape),
        help(
            "columns are the states for `A` and `C`, the inputs for `B` and `D`, the disturbances for `E`"
        )
    )]
    MatrixColumns {
        /// `A`, `B`, `E`, `C` or `D`.
        key: &'static str,
        /// The row (1-based; `u32` keeps the error type small).
        row: u32,
        /// Columns the declarations imply.
        expected: u32,
        /// Columns given.
        got: u32,
        /// The file.
        #[source_code]
        src: NamedSource<String>,
        /// The row.
        #[label("this row")]
        at: SourceSpan,
    },

    /// `A = [[nan, 0.0], [0.0, -1.0]]`.
    #[error("entry ({row}, {column}) of matrix `{key}` is not finite")]
    #[diagnostic(
        code(stlc::plant::non_finite_entry),
        help("matrix entries must be finite numbers")
    )]
    NonFiniteEntry {
        /// `A`, `B`, `E`, `C` or `D`.
        key: &'static str,
        /// The row (1-based).
        row: usize,
        /// The column (1-based).
        column: usize,
        /// The file.
        #[source_code]
        src: NamedSource<String>,
        /// The row holding it.
        #[label("in this row")]
        at: SourceSpan,
    },

    /// A linear model file (`schema = "stlc.model"`) that is no LTI plant: discrete-time, or
    /// with the offsets `f`, `g`.
    #[error(
        "`{path}` is a discrete-time (or offset) linear model file, which is no continuous-time plant"
    )]
    #[diagnostic(
        code(stlc::plant::model_file),
        help(
            "`stlc mpc SPEC --model FILE --duration D` (or `--plant FILE --duration D`) runs it as its own plant, stepped exactly; a continuous-time model file without `f` and `g` is read as an LTI plant everywhere"
        )
    )]
    ModelFile {
        /// The file.
        path: String,
    },

    /// A model file given as a plant that is not a valid model file.
    #[error("invalid model file given as a plant")]
    #[diagnostic(code(stlc::plant::invalid_model_file))]
    InvalidModelFile {
        /// Why the model file was refused.
        #[source]
        #[diagnostic_source]
        source: crate::model::ModelError,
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

    /// A plant file (or [`crate::plant::Plant::with_signals`]) without any `[[input]]` or
    /// `[[output]]`.
    #[error("the plant has no {what}")]
    #[diagnostic(
        code(stlc::plant::no_signal),
        help("declare at least one `[[{what}]]`")
    )]
    NoSignal {
        /// `input` or `output`.
        what: &'static str,
    },

    /// A state, input, disturbance or output in a unit the unit table cannot read.
    #[error("the {kind} `{name}` is in `{unit}`, which is not a known unit")]
    #[diagnostic(code(stlc::plant::unknown_unit))]
    UnknownUnit {
        /// `state`, `input`, `disturbance` or `output`.
        kind: &'static str,
        /// The signal's name.
        name: String,
        /// The unit as written.
        unit: String,
        /// The known units, and the closest one.
        #[help]
        help: String,
    },

    /// `step_signals` called with the wrong number of inputs or disturbances, or an output
    /// with a feedthrough weight count other than the number of inputs.
    #[error("{got} {what} given, the plant has {expected}")]
    #[diagnostic(code(stlc::plant::signal_length))]
    InputLength {
        /// Which list (`inputs`, `disturbances`, `feedthrough weights`).
        what: &'static str,
        /// The plant's number.
        expected: usize,
        /// The number given.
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

    /// A value outside the range its plant file declares for it.
    #[error(
        "{kind} `{name}` = {} {unit} is outside the plant's range [{lo}, {hi}] {unit}",
        crate::text::fmt_num(*.value)
    )]
    #[diagnostic(
        code(stlc::plant::out_of_range),
        help(
            "the plant's equations describe it only within its declared `range`; give a value \
             inside it, or widen `range` in the plant file if the physics allows"
        )
    )]
    OutOfRange {
        /// `"state"`, `"input"` or `"disturbance"`.
        kind: &'static str,
        /// The quantity.
        name: String,
        /// The value given.
        value: f64,
        /// Its unit.
        unit: String,
        /// The range's lower end.
        lo: f64,
        /// The range's upper end.
        hi: f64,
    },

    /// A declared `range` that is not `[lo, hi]` with finite `lo <= hi`.
    #[error("the range of `{name}` is [{lo}, {hi}], not an interval of finite numbers")]
    #[diagnostic(
        code(stlc::plant::bad_range),
        help(
            "write `range = [lo, hi]` with finite numbers and lo <= hi, e.g. `range = [0, 26.5]`"
        )
    )]
    BadRange {
        /// The quantity.
        name: String,
        /// The lower end given.
        lo: f64,
        /// The upper end given.
        hi: f64,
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

    /// An expression plant's expressions (`form = "expr"`): syntax, names, units, output
    /// maps, and evaluations outside their domain.
    #[error(transparent)]
    #[diagnostic(transparent)]
    Expr(#[from] ExprError),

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
    /// The same error with the time of a domain error moved by `offset_s` (a step's time
    /// made a run's); other errors unchanged.
    pub(crate) fn delayed(self, offset_s: f64) -> Self {
        match self {
            PlantError::Expr(e) => PlantError::Expr(e.delayed(offset_s)),
            other => other,
        }
    }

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

/// Everything that can go wrong when reading or evaluating a disturbance series
/// ([`crate::plant::DisturbanceSeries`]).
#[derive(Debug, Error, Diagnostic)]
pub enum SeriesError {
    /// The file could not be opened or read (exit code 2 in the CLI).
    #[error("cannot read disturbance series `{path}`")]
    #[diagnostic(code(stlc::series::io))]
    Io {
        /// The path given.
        path: String,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },

    /// Malformed CSV (a row with the wrong number of fields, invalid UTF-8).
    #[error("malformed CSV in `{path}`{}", line.map(|l| format!(" at line {l}")).unwrap_or_default())]
    #[diagnostic(code(stlc::series::csv))]
    Csv {
        /// The file.
        path: String,
        /// The line, when the reader knows it.
        line: Option<u64>,
        /// The CSV reader's error.
        #[source]
        source: csv::Error,
    },

    /// `time,T_out` when the plant's disturbance is `w`.
    #[error("disturbance series `{path}` has no column `{name}`")]
    #[diagnostic(
        code(stlc::series::missing_column),
        help(
            "the first column is time (s); the others found are {available}; name a column after every disturbance"
        )
    )]
    MissingColumn {
        /// The file.
        path: String,
        /// The disturbance without a column.
        name: String,
        /// The columns found after time, comma-separated.
        available: String,
    },

    /// Two rows with times `600` then `540`, or the same time twice.
    #[error("line {line} of `{path}`: time {time_s} s does not come after {previous_s} s")]
    #[diagnostic(
        code(stlc::series::non_monotone_time),
        help("rows must be sorted by strictly increasing time")
    )]
    NonMonotoneTime {
        /// The file.
        path: String,
        /// The line of the offending row (1-based, header included).
        line: u64,
        /// Its time (s).
        time_s: f64,
        /// The time of the row before (s).
        previous_s: f64,
    },

    /// A cell `nan`, `inf` or `warm`.
    #[error("line {line} of `{path}`: `{text}` in column `{column}` is not a finite number")]
    #[diagnostic(code(stlc::series::not_a_number))]
    NotANumber {
        /// The file.
        path: String,
        /// The line (1-based, header included).
        line: u64,
        /// The column's header.
        column: String,
        /// The cell as written.
        text: String,
    },

    /// A value of a series given per sample ([`crate::plant::DisturbanceSeries::per_sample`])
    /// that is NaN or infinite.
    #[error("disturbance `{name}` is {value} at sample {sample}, not a finite number")]
    #[diagnostic(code(stlc::series::non_finite_sample))]
    NonFiniteSample {
        /// The disturbance.
        name: String,
        /// The sample.
        sample: usize,
        /// The value given.
        value: f64,
    },

    /// A header without rows.
    #[error("disturbance series `{path}` has no rows")]
    #[diagnostic(code(stlc::series::empty))]
    Empty {
        /// The file.
        path: String,
    },

    /// A value asked for outside the rows' time span, with [`crate::plant::Extrapolation::Error`].
    #[error("the disturbance series covers {first_s} s to {last_s} s, not {t_s} s")]
    #[diagnostic(
        code(stlc::series::out_of_range),
        help("extend the file to cover the run and its forecast horizon, or hold the end values")
    )]
    OutOfRange {
        /// The time asked for (s).
        t_s: f64,
        /// The first row's time (s).
        first_s: f64,
        /// The last row's time (s).
        last_s: f64,
    },
}

impl SeriesError {
    /// Whether this is an I/O problem (exit code 2) rather than bad content (exit code 1).
    pub fn is_io(&self) -> bool {
        matches!(self, SeriesError::Io { .. })
    }
}
