//! The open-ended mode of an [`Experiment`] (`stlc mpc --duration`): an [`ExperimentConfig`],
//! a checked [`Spec`] and the run's [`SignalOptions`] → [`Experiment::open_ended`] (the
//! controller, what it simulates, the disturbance series and the initial state) → its closed
//! loop, the same as the paper's.
//!
//! The CLI only parses flags into the config and [`SignalOptions`] and prints; the choices of
//! which plant, which cost and which forecast live here, so every front door makes them the
//! same way.

use std::path::{Path, PathBuf};

use super::config::ExperimentConfig;
use super::error::ExperimentError;
use super::run::Experiment;
use super::setup::{self, PredictorChoice};
use super::simulated::SimulatedPlant;
use crate::hir::Spec;
use crate::model::LinearModel;
use crate::mpc::settings::ReferenceSchedule;
use crate::mpc::{Mpc, MpcSettings, PredictionModel};
use crate::plant::{DisturbanceSeries, Extrapolation, Plant};

/// What an open-ended run is asked for beyond its config (whose `[mpc]` table holds the
/// flags' horizon, cost terms and limits): how long, and the files of `stlc mpc --duration`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SignalOptions {
    /// How long the run lasts, seconds.
    pub duration_s: f64,
    /// The closed loop's samples: `duration_s` in whole periods of the spec (the caller
    /// counts them, refusing a partial last period).
    pub samples: u32,
    /// The controller's linear model file; `None` = the configured predictor.
    pub model: Option<PathBuf>,
    /// The disturbance series (CSV) of the plant and of the controller's forecast.
    pub forecast: Option<PathBuf>,
}

/// What the run simulates: a plant file (or preset), or the user's model itself, stepped
/// exactly.
#[derive(Clone, Debug)]
pub enum Simulated {
    /// A plant file or preset.
    Plant(Plant),
    /// A linear model simulated as its own plant.
    Model(LinearModel),
}

impl Simulated {
    /// The simulated plant, whichever it is.
    pub fn as_dyn(&self) -> &dyn SimulatedPlant {
        match self {
            Simulated::Plant(p) => p,
            Simulated::Model(m) => m,
        }
    }

    /// How a report names it: the plant's name, or the model itself.
    pub fn describe(&self) -> String {
        match self {
            Simulated::Plant(p) => SimulatedPlant::name(p).to_owned(),
            Simulated::Model(_) => "the model itself (simulated exactly)".to_owned(),
        }
    }
}

impl Experiment {
    /// Assembles the open-ended run of `spec` under `config` and `opts`. With a user's
    /// model and no plant, the model itself is the plant; the paper's cost and input bounds
    /// apply only to the paper's plants, any other plant or model gets the cost it is given.
    pub fn open_ended(
        spec: &Spec,
        config: &ExperimentConfig,
        opts: &SignalOptions,
    ) -> Result<Self, ExperimentError> {
        let user_model = opts.model.as_deref().map(load_model).transpose()?;
        // A model file given as `--plant` is simulated as that model, exactly (one schema: a
        // model file is a valid plant).
        let plant_model = match config.plant.name.as_deref() {
            Some(name) if is_model_file(Path::new(name)) => Some(load_model(Path::new(name))?),
            _ => None,
        };
        let (model, simulated): (PredictionModel, Simulated) = match (user_model, plant_model) {
            (Some(m), Some(p)) => (m.into(), Simulated::Model(p)),
            (None, Some(p)) => (p.clone().into(), Simulated::Model(p)),
            (Some(m), None) if config.plant.name.is_none() => {
                (m.clone().into(), Simulated::Model(m))
            }
            (Some(m), None) => (m.into(), Simulated::Plant(setup::load_plant(config)?)),
            (None, None) => {
                let plant = setup::load_plant(config)?;
                let predictor = setup::predictor_for(
                    &PredictorChoice::Configured,
                    &plant,
                    config,
                    spec.period_s,
                )?
                .0;
                (predictor.into(), Simulated::Plant(plant))
            }
        };
        let settings = settings(spec, config, opts)?;
        let mpc = Mpc::new(spec, model, settings)?;
        let plant = simulated.as_dyn();
        let disturbances = disturbances(&mpc, plant, opts.forecast.as_deref())?;
        let x0 = match (&config.plant.x0, &opts.model) {
            (Some(x0), _) => x0.resolve(plant.states().len())?,
            (None, None) => config.plant.x0_or_paper().resolve(plant.states().len())?,
            (None, Some(_)) => {
                return Err(ExperimentError::NoInitialState {
                    states: plant
                        .states()
                        .iter()
                        .map(|q| format!("`{}`", q.name))
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        };
        plant.check_state(&x0)?;
        Experiment::assemble(simulated, config, mpc, disturbances, x0, opts.samples)
    }
}

/// The controller settings of the run: the config's (the paper's cost only on the paper's
/// plants), with no end unless the spec mentions `end` (then the run's duration), and the
/// reference schedules sampled from the config's `references` file.
fn settings(
    spec: &Spec,
    config: &ExperimentConfig,
    opts: &SignalOptions,
) -> Result<MpcSettings, ExperimentError> {
    let paper_setup = opts.model.is_none()
        && config
            .plant
            .name
            .as_deref()
            .is_none_or(|name| Plant::preset_names().any(|p| p == name));
    let mut settings = if paper_setup {
        let mut paper = config.mpc_settings(spec);
        paper.end_s = None;
        paper
    } else {
        config.user_model_settings(spec)
    };
    if spec
        .requirements
        .iter()
        .any(|r| crate::mpc::mentions_end(spec, r.formula))
    {
        settings.end_s = Some(opts.duration_s);
    }
    if let Some(path) = &config.mpc.references {
        settings.cost.reference_schedules =
            reference_schedules(Path::new(path), &settings, spec.period_s, opts.samples)?;
    }
    Ok(settings)
}

/// The series of the controller's disturbances and the plant's, from `forecast`; a run with
/// no disturbance anywhere needs none.
fn disturbances(
    mpc: &Mpc,
    plant: &dyn SimulatedPlant,
    forecast: Option<&Path>,
) -> Result<DisturbanceSeries, ExperimentError> {
    let mut names: Vec<String> = mpc.disturbance_names();
    for d in plant.disturbances() {
        if !names.contains(&d.name) {
            names.push(d.name.clone());
        }
    }
    match forecast {
        Some(forecast) => {
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            Ok(DisturbanceSeries::load(forecast, &refs)?)
        }
        None if names.is_empty() => Ok(DisturbanceSeries::constant(&[])),
        None => Err(ExperimentError::NoForecast {
            names: names.join("`, `"),
        }),
    }
}

/// A linear model file.
fn load_model(path: &Path) -> Result<LinearModel, ExperimentError> {
    LinearModel::load(path).map_err(|e| ExperimentError::Model(Box::new(e)))
}

/// Whether `path` is a readable linear model file (`schema = "stlc.model"`, TOML or JSON)
/// rather than a plant file or preset name.
fn is_model_file(path: &Path) -> bool {
    #[derive(serde::Deserialize)]
    struct Probe {
        schema: Option<String>,
    }
    let Ok(text) = std::fs::read_to_string(path) else {
        return false;
    };
    let probe: Option<Probe> = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        serde_json::from_str(&text).ok()
    } else {
        toml::from_str(&text).ok()
    };
    probe.and_then(|p| p.schema).as_deref() == Some(crate::model::MODEL_SCHEMA)
}

/// The reference schedules of `--references`: every column after the time names a tracked
/// output; each is sampled at every sample of the run and of the last plan's horizon.
fn reference_schedules(
    path: &Path,
    settings: &MpcSettings,
    period_s: f64,
    samples: u32,
) -> Result<Vec<ReferenceSchedule>, ExperimentError> {
    let shown = path.display().to_string();
    let text = crate::diag::read_text(path).map_err(ExperimentError::ReferenceFile)?;
    let header = text.lines().next().unwrap_or_default();
    let names: Vec<&str> = header.split(',').skip(1).map(str::trim).collect();
    if names.is_empty() {
        // A file of times alone would change no reference: refused rather than ignored.
        return Err(ExperimentError::NoReferenceColumn { path: shown });
    }
    if let Some(stray) = names
        .iter()
        .find(|n| !settings.cost.outputs.iter().any(|o| o.signal == **n))
    {
        return Err(ExperimentError::UntrackedReference {
            path: shown,
            column: (*stray).to_owned(),
        });
    }
    let series = DisturbanceSeries::from_reader(text.as_bytes(), &shown, &names)?
        .with_extrapolation(Extrapolation::Hold);
    // Samples 0 ..= the run's last, plus a horizon beyond it for the last plans.
    let count = samples as usize + settings.horizon + 1;
    let mut values = vec![Vec::with_capacity(count); names.len()];
    for k in 0..count {
        let row = series.at(k as f64 * period_s)?;
        for (column, v) in values.iter_mut().zip(row) {
            column.push(v);
        }
    }
    Ok(names
        .iter()
        .zip(values)
        .map(|(name, values)| ReferenceSchedule {
            signal: (*name).to_owned(),
            values,
        })
        .collect())
}
