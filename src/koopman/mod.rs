//! The `koopman` pass: a [`Plant`] (or transition data, or a log) and a [`Dictionary`] → a
//! linear [`Predictor`] (a [`crate::LinearModel`] plus a [`Lifting`]) by EDMD with control for
//! any number of inputs and disturbances (paper Section 4.2), or the linearized baseline;
//! predictor files in JSON; validation against the plant or on held-out episodes.
//!
//! Entry points: [`fit`] and [`fit_linearized`].

mod data;
mod data_error;
mod delay;
mod dictionary;
mod edmd;
mod error;
mod excite;
mod file;
mod gram;
mod lifted;
mod linearize;
mod log;
mod predictor;
mod rbf;
mod regression;
mod samples;
mod validate;

pub use data::{
    DATA_TOLERANCE, MAX_SAMPLES, PAPER_P_OFF, PAPER_PERIOD_S, PAPER_SAMPLES, PAPER_U_RANGE,
    PAPER_W0, PAPER_X_RANGE, Sampling, SignalNames, Transitions, csv_header, generate, read_csv,
    read_csv_from, write_csv,
};
pub use delay::{Delays, History, MAX_DELAY};
pub use dictionary::{Dictionary, MAX_DEGREE, format_monomial};
pub use edmd::{fit_edmd, fit_edmd_with};
pub use error::{DataError, KoopmanError, Regression, SignalKind};
pub use excite::{
    DEFAULT_EPISODE_LENGTH, DEFAULT_EPISODES, DEFAULT_HOLD, DesignOptions, EpisodeDesign,
    Excitation, MAX_EQUILIBRIUM_CORNERS, MULTISINE_HARMONICS, RangeSource, SignalRange,
    generate_episodes,
};
pub use linearize::{
    DEFAULT_OPERATING_OUTPUT, Nominal, linearize, linearize_signals, operating_point,
};
pub use log::{
    EPISODE_COLUMN, Log, LogOptions, TIME_COLUMN, TIME_GRID_TOLERANCE, is_transition_header,
    read_data, read_data_from, read_log_from, write_log,
};
pub use predictor::{
    Conditioning, FitInfo, Lifting, OperatingPoint, OutputErrors, OutputMap, PREDICTOR_SCHEMA,
    PREDICTOR_VERSION, Predictor, PredictorKind, Quantity, Signature, Validation,
};
pub use rbf::{
    KMEANS_ITERATIONS, KMEANS_MAX_SAMPLES, MAX_RBF, Rbf, RbfKind, read_centres, read_centres_from,
};
pub use regression::{DIRECT_SVD_MAX_SAMPLES, QR_CHUNK_ROWS, rank_tolerance, takes_direct_svd};
pub use samples::SampleRows;
pub use validate::{
    ERROR_QUANTILE, VALIDATION_HORIZON, VALIDATION_SEED_OFFSET, VALIDATION_STEPS,
    VALIDATION_TRAJECTORIES, validate, validate_episodes,
};

use std::borrow::Cow;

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
        data: Transitions<'static>,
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
fn split(
    data: &Transitions,
    holdout: f64,
) -> Result<(Transitions<'static>, Transitions<'static>), KoopmanError> {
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

/// The ridge parameters `--ridge auto` tries ([`fit_choosing_ridge`]): plain least squares,
/// then every decade from 1e-12 (about the rounding of a well-scaled regression) to 1e-2
/// (where the penalty is a hundredth of a scaled regressor's mean square, far past any
/// regularisation that keeps the fit).
pub const RIDGE_CANDIDATES: [f64; 12] = [
    0.0, 1e-12, 1e-11, 1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2,
];

/// One ridge parameter tried by [`fit_choosing_ridge`] and its validation score.
#[derive(Clone, Debug, PartialEq)]
pub struct RidgeTrial {
    /// The ridge parameter (0: plain least squares).
    pub lambda: f64,
    /// Its score: the validation RMS error averaged over the depths, summed over the outputs
    /// (episode validation), or the RMS error at the horizon (the paper's validation); `None`
    /// when that fit failed (a rank-deficient regression without ridge).
    pub score: Option<f64>,
}

/// The data `opts` describe, drawn once: the transitions (given ones borrowed, not copied),
/// the paper's sampling or the design they came from, the file they were read from, and their
/// period.
type Drawn<'a> = (
    Cow<'a, Transitions<'static>>,
    Option<Sampling>,
    Option<EpisodeDesign>,
    Option<String>,
    f64,
);

fn draw<'a>(plant: &Plant, opts: &'a FitOptions) -> Result<Drawn<'a>, KoopmanError> {
    Ok(match &opts.data {
        DataSource::Generate(s) => (
            Cow::Owned(generate(plant, s)?),
            Some(s.clone()),
            None,
            None,
            s.period_s,
        ),
        DataSource::Episodes(d) => (
            Cow::Owned(generate_episodes(plant, d)?),
            None,
            Some(d.clone()),
            None,
            d.period_s,
        ),
        DataSource::Given {
            data,
            file,
            period_s,
        } => (
            Cow::Borrowed(data),
            None,
            None,
            Some(file.clone()),
            *period_s,
        ),
    })
}

/// Fits an EDMD predictor of `plant` and validates it.
pub fn fit(plant: &Plant, opts: &FitOptions) -> Result<Predictor, KoopmanError> {
    let drawn = draw(plant, opts)?;
    fit_drawn(plant, opts, drawn)
}

/// [`fit`] on data already drawn.
fn fit_drawn(
    plant: &Plant,
    opts: &FitOptions,
    (data, sampling, design, file, period): Drawn<'_>,
) -> Result<Predictor, KoopmanError> {
    let seed = design.as_ref().map_or(0, |d| d.seed);
    let (mut predictor, validated) = fit_split(
        Signature::from(plant),
        opts,
        &data,
        file.as_deref(),
        period,
        seed,
    )?;
    predictor.fit.sampling = sampling;
    if !validated && let Some((s, seed)) = &opts.validation {
        predictor.fit.validation = Some(validate(&predictor, plant, s, *seed)?);
    }
    predictor.fit.excitation = design;
    Ok(predictor)
}

/// [`fit`] with the ridge parameter chosen by validation: the data are drawn once, fitted
/// with every one of `candidates` (e.g. [`RIDGE_CANDIDATES`]; `opts.ridge` is ignored) and
/// validated as `opts` asks (held-out episodes or the paper's trajectories, which must be
/// asked for); the predictor with the smallest score ([`RidgeTrial`]) is returned, the first
/// of equal ones, with every trial. A candidate whose fit fails is skipped (a rank-deficient
/// problem fits only with some ridge); if all fail, the last error is returned.
pub fn fit_choosing_ridge(
    plant: &Plant,
    opts: &FitOptions,
    candidates: &[f64],
) -> Result<(Predictor, Vec<RidgeTrial>), KoopmanError> {
    if opts.holdout.is_none() && opts.validation.is_none() {
        return Err(DataError::RidgeNeedsValidation.into());
    }
    let drawn = draw(plant, opts)?;
    choose_ridge(candidates, |lambda| {
        let mut trial = opts.clone();
        trial.ridge = (lambda > 0.0).then_some(lambda);
        // Each trial fits a copy of the one draw.
        fit_drawn(plant, &trial, drawn.clone())
    })
}

/// [`fit_measured`] with the ridge parameter chosen by validation on held-out episodes, as
/// [`fit_choosing_ridge`] does.
pub fn fit_measured_choosing_ridge(
    signature: &Signature,
    opts: &FitOptions,
    candidates: &[f64],
) -> Result<(Predictor, Vec<RidgeTrial>), KoopmanError> {
    if opts.holdout.is_none() {
        return Err(DataError::RidgeNeedsValidation.into());
    }
    choose_ridge(candidates, |lambda| {
        let mut trial = opts.clone();
        trial.ridge = (lambda > 0.0).then_some(lambda);
        fit_measured(signature.clone(), &trial)
    })
}

/// The fit of the candidate with the smallest validation score, and every trial.
fn choose_ridge(
    candidates: &[f64],
    mut fit: impl FnMut(f64) -> Result<Predictor, KoopmanError>,
) -> Result<(Predictor, Vec<RidgeTrial>), KoopmanError> {
    let mut best: Option<(f64, Predictor)> = None;
    let mut trials = Vec::with_capacity(candidates.len());
    let mut last_error = None;
    for &lambda in candidates {
        match fit(lambda) {
            Ok(p) => {
                let score = p.fit.validation.as_ref().map(validation_score);
                trials.push(RidgeTrial { lambda, score });
                if let Some(score) = score
                    && best.as_ref().is_none_or(|(b, _)| score < *b)
                {
                    best = Some((score, p));
                }
            }
            Err(e) => {
                trials.push(RidgeTrial {
                    lambda,
                    score: None,
                });
                last_error = Some(e);
            }
        }
    }
    match (best, last_error) {
        (Some((_, p)), _) => Ok((p, trials)),
        (None, Some(e)) => Err(e),
        (None, None) => Err(DataError::RidgeNeedsValidation.into()),
    }
}

/// The score [`fit_choosing_ridge`] minimises (see [`RidgeTrial::score`]).
fn validation_score(v: &Validation) -> f64 {
    if v.outputs.is_empty() {
        return v.horizon_rms;
    }
    v.outputs
        .iter()
        .map(|o| o.rms.iter().sum::<f64>() / o.rms.len().max(1) as f64)
        .sum()
}

/// The signature of a predictor fitted from a log of measured signals alone (output-only
/// K-MPC, Korda and Mezic 2018): its states are the `measured` signals (states or outputs of
/// `plant`, by name, with their units, in the order given), its inputs are the plant's, and
/// its disturbances are those of the plant that the log records (`columns`, its header). A
/// disturbance the log does not record is unmeasured: the fit leaves its effect to the
/// dynamics (a constant one, to the bias of the measured signals' regression).
pub fn measured_signature(
    plant: &Plant,
    measured: &[String],
    columns: &[String],
) -> Result<Signature, KoopmanError> {
    let quantity = |v: &crate::plant::Variable| Quantity::new(v.name.clone(), v.unit.clone());
    let states = measured
        .iter()
        .map(|name| {
            plant
                .states()
                .iter()
                .find(|s| &s.name == name)
                .or_else(|| {
                    plant
                        .outputs()
                        .iter()
                        .map(|o| &o.variable)
                        .find(|o| &o.name == name)
                })
                .map(quantity)
                .ok_or_else(|| DataError::UnknownMeasured {
                    name: name.clone(),
                    known: plant
                        .states()
                        .iter()
                        .chain(plant.outputs().iter().map(|o| &o.variable))
                        .map(|v| format!("`{}`", v.name))
                        .collect::<Vec<_>>()
                        .join(", "),
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Signature {
        name: plant.name().to_owned(),
        states,
        inputs: plant.inputs().iter().map(quantity).collect(),
        disturbances: plant
            .disturbances()
            .iter()
            .filter(|d| columns.contains(&d.name))
            .map(quantity)
            .collect(),
        outputs: Vec::new(),
    })
}

/// Fits an EDMD predictor over `signature`'s signals (see [`measured_signature`]) from the
/// log in `opts.data` (which must be [`DataSource::Given`]: generated data record every state)
/// and validates it on held-out episodes when `opts.holdout` is set.
pub fn fit_measured(signature: Signature, opts: &FitOptions) -> Result<Predictor, KoopmanError> {
    let DataSource::Given {
        data,
        file,
        period_s,
    } = &opts.data
    else {
        return Err(DataError::MeasuredNeedsData.into());
    };
    let (predictor, _) = fit_split(signature, opts, data, Some(file), *period_s, 0)?;
    Ok(predictor)
}

/// What [`fit`] and [`fit_measured`] share: the split by episode (`opts.holdout`), the fit of
/// the training part over `signature` and its validation on the held-out episodes (`seed` is
/// recorded with it). Returns the predictor and whether it was validated.
fn fit_split(
    signature: Signature,
    opts: &FitOptions,
    data: &Transitions,
    file: Option<&str>,
    period: f64,
    seed: u64,
) -> Result<(Predictor, bool), KoopmanError> {
    // Without a held-out share the data are fitted where they are (a log of 10^6
    // transitions is not copied).
    let (train, test) = match opts.holdout {
        Some(h) => {
            let (train, test) = split(data, h)?;
            (Cow::Owned(train), Some(test))
        }
        None => (Cow::Borrowed(data), None),
    };
    if let Some(path) = file {
        let (inputs, disturbances) = (signature.inputs.len(), signature.disturbances.len());
        let need = opts.dictionary.len() + inputs + disturbances;
        if train.len() < need {
            return Err(DataError::LogTooFewSamples {
                path: path.to_owned(),
                got: train.len(),
                need,
                observables: opts.dictionary.len(),
                inputs,
                disturbances,
            }
            .into());
        }
    }
    let mut predictor = fit_edmd_with(signature, &opts.dictionary, &train, period, opts.ridge)?;
    predictor.fit.data_file = file.map(str::to_owned);
    let Some(test) = &test else {
        return Ok((predictor, false));
    };
    predictor.fit.training_episodes = Some(train.episodes());
    predictor.fit.validation = Some(validate_episodes(&predictor, test, seed)?);
    Ok((predictor, true))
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
