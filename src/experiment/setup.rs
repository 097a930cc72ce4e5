//! Experiment ingredients from settings: a plant name or file → [`Plant`], a predictor file or
//! the in-process fits → [`Predictor`] (the default Koopman predictor, the linearized
//! baseline).

use crate::koopman::{
    self, DEFAULT_OPERATING_OUTPUT, DataSource, DesignOptions, Dictionary, EpisodeDesign,
    Excitation, FitOptions, Nominal, Predictor, Sampling,
};
use crate::plant::Plant;

use super::config::ExperimentConfig;
use super::error::ExperimentError;

/// The monomial degree of the in-process fit of a plant that is not the paper's: `stlc fit`'s
/// default dictionary (`degree:2`, the states and their products).
pub const USER_PLANT_DEGREE: u32 = 2;
/// The excitation of that fit: `stlc fit`'s default for such plants (random levels held a
/// few periods, over the declared ranges).
pub const USER_PLANT_EXCITATION: Excitation = Excitation::Steps;

/// The held-out validation of an in-process fit: only `--margin auto` needs it (its error
/// quantiles), drawn as `stlc fit` draws them.
fn validation_for(config: &ExperimentConfig) -> Option<(Sampling, u64)> {
    config.mpc.margin_auto.then(|| {
        (
            Sampling::paper(config.predictor.samples, config.predictor.seed),
            config
                .predictor
                .seed
                .wrapping_add(koopman::VALIDATION_SEED_OFFSET),
        )
    })
}

/// `--margin auto`: the config's per-depth tightening from `predictor`'s validated error
/// quantiles (a no-op unless `mpc.margin_auto`).
pub fn resolve_margin(
    config: &mut ExperimentConfig,
    predictor: &Predictor,
) -> Result<(), ExperimentError> {
    if !config.mpc.margin_auto {
        return Ok(());
    }
    match predictor.fit.validation.as_ref() {
        Some(v) if !v.error_quantiles.is_empty() => {
            config
                .mpc
                .settings
                .margin_per_depth
                .clone_from(&v.error_quantiles);
            Ok(())
        }
        _ => Err(ExperimentError::NoErrorQuantiles),
    }
}

/// Which predictor a run uses.
#[derive(Clone, Debug, PartialEq)]
pub enum PredictorChoice {
    /// The config's file if it names one, else the default Koopman fit (K-MPC).
    Configured,
    /// The linearized baseline at the default operating point (L-MPC).
    Linearized,
}

/// The plant of the settings: a preset name or a plant file.
pub fn load_plant(config: &ExperimentConfig) -> Result<Plant, ExperimentError> {
    let name = config.plant.name_or_paper();
    Plant::load(name).map_err(|source| ExperimentError::PlantLoad {
        name: name.to_owned(),
        source: Box::new(source),
    })
}

/// The paper's Koopman predictor of `plant`: 16 observables, K samples, the config's seed.
pub fn fit_default_koopman(
    plant: &Plant,
    config: &ExperimentConfig,
) -> Result<Predictor, ExperimentError> {
    let opts = FitOptions {
        dictionary: Dictionary::paper(),
        data: DataSource::Generate(Sampling::paper(
            config.predictor.samples,
            config.predictor.seed,
        )),
        validation: validation_for(config),
        holdout: None,
        ridge: None,
    };
    Ok(koopman::fit(plant, &opts)?)
}

/// The in-process Koopman predictor of a plant that is not the paper's, as `stlc fit` fits
/// it by default: every monomial up to degree [`USER_PLANT_DEGREE`], episodes of a
/// [`USER_PLANT_EXCITATION`] design over the plant's declared ranges at the spec's period,
/// validated on held-out episodes. The paper's dictionary and sampling (six states, its
/// input and temperature ranges) would be wrong for such a plant.
pub fn fit_user_plant(
    plant: &Plant,
    config: &ExperimentConfig,
    period_s: f64,
) -> Result<Predictor, ExperimentError> {
    let mut design_options =
        DesignOptions::new(USER_PLANT_EXCITATION, config.predictor.seed, period_s);
    // A disturbance without a declared range is held at the run's own value.
    if plant.disturbances().iter().any(|d| d.range.is_none()) {
        design_options.constant_disturbance = Some(config.plant.w);
    }
    let opts = FitOptions {
        dictionary: Dictionary::up_to_degree(plant.dim(), USER_PLANT_DEGREE),
        data: DataSource::Episodes(EpisodeDesign::for_plant(plant, &design_options)?),
        validation: None,
        holdout: Some(koopman::DEFAULT_HOLDOUT),
        ridge: None,
    };
    Ok(koopman::fit(plant, &opts)?)
}

/// The linearized baseline: the plant's Jacobian at the equilibrium whose output is
/// [`DEFAULT_OPERATING_OUTPUT`] (40 degC) at the config's disturbance, discretized with the
/// spec's period.
pub fn fit_linearized(
    plant: &Plant,
    config: &ExperimentConfig,
    period_s: f64,
) -> Result<Predictor, ExperimentError> {
    Ok(koopman::fit_linearized(
        plant,
        Nominal::Output(DEFAULT_OPERATING_OUTPUT),
        config.plant.w,
        period_s,
        validation_for(config),
    )?)
}

/// The predictor for `choice`, and a description for reports.
pub fn predictor_for(
    choice: &PredictorChoice,
    plant: &Plant,
    config: &ExperimentConfig,
    period_s: f64,
) -> Result<(Predictor, String), ExperimentError> {
    match (choice, &config.predictor.file) {
        (PredictorChoice::Linearized, _) => Ok((
            fit_linearized(plant, config, period_s)?,
            format!("linearized model at y = {DEFAULT_OPERATING_OUTPUT} degC"),
        )),
        (PredictorChoice::Configured, Some(file)) => Ok((
            Predictor::load(std::path::Path::new(file))?,
            format!("predictor `{file}`"),
        )),
        (PredictorChoice::Configured, None) if koopman::is_paper_plant(plant) => Ok((
            fit_default_koopman(plant, config)?,
            format!(
                "Koopman predictor (16 observables, K = {}, seed {}, fitted in-process)",
                config.predictor.samples, config.predictor.seed
            ),
        )),
        (PredictorChoice::Configured, None) => {
            let predictor = fit_user_plant(plant, config, period_s)?;
            let label = format!(
                "Koopman predictor ({} observables: monomials up to degree {USER_PLANT_DEGREE} over a steps design on the declared ranges, seed {}, fitted in-process)",
                Dictionary::up_to_degree(plant.dim(), USER_PLANT_DEGREE).len(),
                config.predictor.seed
            );
            Ok((predictor, label))
        }
    }
}
