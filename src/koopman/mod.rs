//! The `koopman` pass: a [`Plant`] (or transition data, or a log) and a [`Dictionary`] → a
//! linear [`Predictor`] (a [`crate::LinearModel`] plus a [`Lifting`]) by EDMD with control for
//! any number of inputs and disturbances (paper Section 4.2), or the linearized baseline;
//! predictor files in JSON; validation against the plant or on held-out episodes.
//!
//! Entry points: [`fit`] and [`fit_linearized`].

mod data;
mod delay;
mod dictionary;
mod edmd;
mod error;
mod excite;
mod file;
mod linearize;
mod log;
mod predictor;
mod rbf;
mod validate;

pub use data::{
    DATA_TOLERANCE, MAX_SAMPLES, PAPER_P_OFF, PAPER_PERIOD_S, PAPER_SAMPLES, PAPER_U_RANGE,
    PAPER_W0, PAPER_X_RANGE, Sampling, SignalNames, Transitions, csv_header, generate, read_csv,
    read_csv_from, write_csv,
};
pub use delay::{Delays, History, MAX_DELAY};
pub use dictionary::{Dictionary, MAX_DEGREE, format_monomial};
pub use edmd::{fit_edmd, fit_edmd_with, rank_tolerance};
pub use error::{DataError, KoopmanError, Regression, SignalKind};
pub use excite::{
    DEFAULT_EPISODE_LENGTH, DEFAULT_EPISODES, DEFAULT_HOLD, DesignOptions, EpisodeDesign,
    Excitation, MAX_EQUILIBRIUM_CORNERS, MULTISINE_HARMONICS, RangeSource, SignalRange,
    generate_episodes,
};
pub use linearize::{DEFAULT_OPERATING_OUTPUT, Nominal, linearize, operating_point};
pub use log::{
    EPISODE_COLUMN, Log, LogOptions, TIME_COLUMN, TIME_GRID_TOLERANCE, is_transition_header,
    read_data, read_data_from, read_log_from, write_log,
};
pub use predictor::{
    Conditioning, FitInfo, Lifting, OperatingPoint, OutputErrors, OutputMap, PREDICTOR_SCHEMA,
    PREDICTOR_VERSION, Predictor, PredictorKind, Quantity, Signature, Validation,
};
pub use rbf::{KMEANS_ITERATIONS, MAX_RBF, Rbf, RbfKind};
pub use validate::{
    ERROR_QUANTILE, VALIDATION_HORIZON, VALIDATION_SEED_OFFSET, VALIDATION_STEPS,
    VALIDATION_TRAJECTORIES, validate, validate_episodes,
};

use crate::plant::Plant;

/// The share of episodes held out for validation by default (every fifth).
pub const DEFAULT_HOLDOUT: f64 = 0.2;

/// Where the training transitions come from.
#[derive(Clone, Debug, PartialEq)]
pub enum DataSource {
    /// Drawn from the plant as in the paper (independent transitions).
    Generate(Sampling),
    /// Episodes drawn from the plant by a design over its declared ranges.
    Episodes(EpisodeDesign),
    /// Given (read from a file named `file`).
    Given {
        /// The transitions.
        data: Transitions,
        /// Their file, for the fit metadata and errors.
        file: String,
        /// Their sampling period (s).
        period_s: f64,
    },
}

/// Everything [`fit`] needs besides the plant.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// The observables.
    pub dictionary: Dictionary,
    /// The training data.
    pub data: DataSource,
    /// The paper's validation: the distributions and seed of held-out trajectories of the
    /// plant (`None` skips it).
    pub validation: Option<(Sampling, u64)>,
    /// Validation on held-out episodes of the data instead: the share of episodes held out
    /// (spread evenly: with 0.2 every fifth). Takes precedence over `validation`.
    pub holdout: Option<f64>,
    /// The ridge parameter of the dynamics regression (see [`fit_edmd_with`]).
    pub ridge: Option<f64>,
}

impl FitOptions {
    /// Options with a dictionary and data, no validation, no ridge.
    pub fn new(dictionary: Dictionary, data: DataSource) -> FitOptions {
        FitOptions {
            dictionary,
            data,
            validation: None,
            holdout: None,
            ridge: None,
        }
    }
}

/// Whether `plant` is one of the paper's warm-water presets (six states, one input, one
/// disturbance), whose default data are the paper's sampling ([`Sampling::paper`]).
pub fn is_paper_plant(plant: &Plant) -> bool {
    Plant::preset_names().any(|n| n == plant.name())
        && plant.dim() == 6
        && plant.inputs().len() == 1
        && plant.disturbances().len() == 1
}

/// Whether episode `index` of `episodes` is held out when a share `holdout` is: the
/// held-out ones are spread evenly (0.2: indices 4, 9, 14, ..).
fn held_out(index: usize, holdout: f64) -> bool {
    let at = |i: usize| (i as f64 * holdout).floor();
    at(index + 1) > at(index)
}

/// Splits `data` by episode into training and held-out transitions.
fn split(data: &Transitions, holdout: f64) -> Result<(Transitions, Transitions), KoopmanError> {
    let mut ids = data.episode.clone();
    ids.dedup();
    // INVARIANT: episode ids are non-decreasing, so `ids` is sorted.
    let position = |e: usize| ids.binary_search(&e).unwrap_or(0);
    let test = data.select(|e| held_out(position(e), holdout));
    let train = data.select(|e| !held_out(position(e), holdout));
    if test.is_empty() || train.is_empty() {
        return Err(DataError::TooFewEpisodes {
            episodes: ids.len(),
        }
        .into());
    }
    Ok((train, test))
}

/// Fits an EDMD predictor of `plant` and validates it.
pub fn fit(plant: &Plant, opts: &FitOptions) -> Result<Predictor, KoopmanError> {
    let (data, sampling, design, file, period) = match &opts.data {
        DataSource::Generate(s) => (generate(plant, s)?, Some(s.clone()), None, None, s.period_s),
        DataSource::Episodes(d) => (
            generate_episodes(plant, d)?,
            None,
            Some(d.clone()),
            None,
            d.period_s,
        ),
        DataSource::Given {
            data,
            file,
            period_s,
        } => (data.clone(), None, None, Some(file.clone()), *period_s),
    };
    let (train, test) = match opts.holdout {
        Some(h) => {
            let (train, test) = split(&data, h)?;
            (train, Some(test))
        }
        None => (data, None),
    };
    if let Some(path) = &file {
        let need = opts.dictionary.len() + plant.inputs().len() + plant.disturbances().len();
        if train.len() < need {
            return Err(DataError::LogTooFewSamples {
                path: path.clone(),
                got: train.len(),
                need,
                observables: opts.dictionary.len(),
                inputs: plant.inputs().len(),
                disturbances: plant.disturbances().len(),
            }
            .into());
        }
    }
    let mut predictor = fit_edmd_with(plant, &opts.dictionary, &train, period, opts.ridge)?;
    predictor.fit.sampling = sampling;
    predictor.fit.data_file = file;
    if let Some(test) = &test {
        predictor.fit.training_episodes = Some(train.episodes());
        let seed = design.as_ref().map_or(0, |d| d.seed);
        predictor.fit.validation = Some(validate_episodes(&predictor, test, seed)?);
    } else if let Some((s, seed)) = &opts.validation {
        predictor.fit.validation = Some(validate(&predictor, plant, s, *seed)?);
    }
    predictor.fit.excitation = design;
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
    if plant.inputs().len() != 1 || plant.disturbances().len() != 1 {
        return Err(KoopmanError::LinearizeSignals {
            inputs: plant.inputs().len(),
            disturbances: plant.disturbances().len(),
        });
    }
    let u_guess = 0.5 * (PAPER_U_RANGE.0 + PAPER_U_RANGE.1);
    let op = operating_point(plant, nominal, w, u_guess)?;
    let mut predictor = linearize(plant, &op, period_s)?;
    if let Some((s, seed)) = &validation {
        predictor.fit.validation = Some(validate(&predictor, plant, s, *seed)?);
    }
    Ok(predictor)
}

#[cfg(test)]
mod tests {
    use super::held_out;

    #[test]
    fn the_held_out_episodes_are_spread_evenly() {
        let picked: Vec<usize> = (0..20).filter(|&i| held_out(i, 0.2)).collect();
        assert_eq!(picked, [4, 9, 14, 19]);
        let half: Vec<usize> = (0..6).filter(|&i| held_out(i, 0.5)).collect();
        assert_eq!(half, [1, 3, 5]);
        // A share too small for the data holds nothing out (then the split is an error).
        assert!((0..3).all(|i| !held_out(i, 0.2)));
    }
}
