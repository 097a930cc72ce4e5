//! The `koopman` pass: a [`Plant`] (or transition data) and a [`Dictionary`] → a linear
//! [`Predictor`] (a [`crate::LinearModel`] plus a [`Lifting`]) by EDMD (paper Section 4.2), or the linearized baseline; predictor files in
//! JSON; validation against the plant.
//!
//! Entry points: [`fit`] and [`fit_linearized`].

mod data;
mod dictionary;
mod edmd;
mod error;
mod linearize;
mod predictor;
mod validate;

pub use data::{
    DATA_TOLERANCE, MAX_SAMPLES, PAPER_P_OFF, PAPER_PERIOD_S, PAPER_SAMPLES, PAPER_U_RANGE,
    PAPER_W0, PAPER_X_RANGE, Sampling, Transitions, csv_header, generate, read_csv, read_csv_from,
    write_csv,
};
pub use dictionary::{Dictionary, MAX_DEGREE, format_monomial};
pub use edmd::{fit_edmd, rank_tolerance};
pub use error::{KoopmanError, Regression};
pub use linearize::{DEFAULT_OPERATING_OUTPUT, Nominal, linearize, operating_point};
pub use predictor::{
    Conditioning, FitInfo, Lifting, OperatingPoint, OutputMap, PREDICTOR_SCHEMA, PREDICTOR_VERSION,
    Predictor, PredictorKind, Quantity, Validation,
};
pub use validate::{
    VALIDATION_HORIZON, VALIDATION_SEED_OFFSET, VALIDATION_STEPS, VALIDATION_TRAJECTORIES, validate,
};

use crate::plant::Plant;

/// Where the training transitions come from.
#[derive(Clone, Debug, PartialEq)]
pub enum DataSource {
    /// Drawn from the plant as in the paper.
    Generate(Sampling),
    /// Given (read from a file named `file`).
    Given {
        /// The transitions.
        data: Transitions,
        /// Their file, for the fit metadata.
        file: String,
    },
}

/// Everything [`fit`] needs besides the plant.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// The observables.
    pub dictionary: Dictionary,
    /// The training data.
    pub data: DataSource,
    /// The distributions and seed of the held-out validation trajectories; `None` skips
    /// validation.
    pub validation: Option<(Sampling, u64)>,
}

/// Fits an EDMD predictor of `plant` and validates it.
pub fn fit(plant: &Plant, opts: &FitOptions) -> Result<Predictor, KoopmanError> {
    let (data, sampling, file) = match &opts.data {
        DataSource::Generate(s) => (generate(plant, s)?, Some(s.clone()), None),
        DataSource::Given { data, file } => (data.clone(), None, Some(file.clone())),
    };
    let period = sampling.as_ref().map_or(PAPER_PERIOD_S, |s| s.period_s);
    let mut predictor = fit_edmd(plant, &opts.dictionary, &data, period)?;
    predictor.fit.sampling = sampling;
    predictor.fit.data_file = file;
    if let Some((s, seed)) = &opts.validation {
        predictor.fit.validation = Some(validate(&predictor, plant, s, *seed)?);
    }
    Ok(predictor)
}

/// The linearized baseline of `plant` at the operating point for `nominal` (disturbance
/// `w`), period `period_s`, validated like [`fit`] if `validation` is given.
pub fn fit_linearized(
    plant: &Plant,
    nominal: Nominal,
    w: f64,
    period_s: f64,
    validation: Option<(Sampling, u64)>,
) -> Result<Predictor, KoopmanError> {
    let u_guess = 0.5 * (PAPER_U_RANGE.0 + PAPER_U_RANGE.1);
    let op = operating_point(plant, nominal, w, u_guess)?;
    let mut predictor = linearize(plant, &op, period_s)?;
    if let Some((s, seed)) = &validation {
        predictor.fit.validation = Some(validate(&predictor, plant, s, *seed)?);
    }
    Ok(predictor)
}
