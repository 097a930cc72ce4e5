//! One compiled experiment for both modes of `stlc mpc`: the paper's closed loop to the
//! spec's `end` ([`Experiment::new`], [`Experiment::with_disturbances`]: a plant, a predictor
//! and a config) and an open-ended run over named signals ([`Experiment::open_ended`] in
//! `signals.rs`: a user's model, plant and forecast) → [`Experiment::run`] through the one
//! closed loop ([`super::run_closed_loop`]'s `run_wired`), with the controller compiled once.

use super::closed_loop::{
    Measured, MpcOutcome, Observer, Wiring, check_states_match, check_x0, run_wired,
};
use super::config::ExperimentConfig;
use super::error::ExperimentError;
use super::signals::Simulated;
use super::trace::{ClosedLoopTrace, StepRecord};
use super::verify::SampleVerdict;
use crate::hir::Spec;
use crate::mpc::{Decision, Measurement, Mpc, MpcSettings, PredictionModel};
use crate::plant::{DisturbanceSeries, Plant};

/// A compiled closed-loop experiment, shareable between threads (the sweep runs many).
#[derive(Clone, Debug)]
pub struct Experiment {
    simulated: Simulated,
    /// The config, its `[mpc]` table resolved to the controller's settings.
    config: ExperimentConfig,
    /// The controller with an empty history; every run starts from a copy.
    mpc: Mpc,
    /// The samples of a run: `K = end / h`, or the open-ended run's length.
    samples: u32,
    disturbances: DisturbanceSeries,
    wiring: Wiring,
    /// The initial state an open-ended run was assembled with; `None` when every run is
    /// given its own ([`Experiment::new`]).
    x0: Option<Vec<f64>>,
}

impl Experiment {
    /// Compiles an experiment with the config's constant disturbance (`plant.w`, the paper's
    /// outside temperature): checks the predictor against the plant, builds the controller
    /// from the config's settings. A plant with several disturbances needs
    /// [`Experiment::with_disturbances`].
    pub fn new(
        spec: &Spec,
        plant: Plant,
        model: impl Into<PredictionModel>,
        config: ExperimentConfig,
    ) -> Result<Self, ExperimentError> {
        if plant.disturbances().len() > 1 {
            return Err(ExperimentError::ConfigValue {
                key: "plant.w",
                reason: "is one constant disturbance, and this plant has several: give the \
                         experiment a disturbance series",
            });
        }
        let w = config.plant.w;
        let constant: Vec<(&str, f64)> = plant
            .disturbances()
            .iter()
            .map(|d| (d.name.as_str(), w))
            .collect();
        let series = DisturbanceSeries::constant(&constant);
        Self::with_disturbances(spec, plant, model, config, series)
    }

    /// Compiles an experiment whose plant and forecast follow `disturbances` (by name; it must
    /// cover the run and the last horizon).
    pub fn with_disturbances(
        spec: &Spec,
        plant: Plant,
        model: impl Into<PredictionModel>,
        config: ExperimentConfig,
        disturbances: DisturbanceSeries,
    ) -> Result<Self, ExperimentError> {
        config.validate()?;
        let model = model.into();
        let measured = check_states_match(&model, &plant)?;
        // The paper's cost and reference (40 degC) are the warm-water plant's; another plant
        // gets only the cost its config gives.
        let settings = if crate::koopman::is_paper_plant(&plant) {
            config.mpc_settings(spec)
        } else {
            config.own_cost_settings(spec)
        };
        let mpc = Mpc::new(spec, model, settings.clone())?;
        let mut wiring = Wiring::new(&mpc, &plant, &disturbances)?;
        wiring.measured = measured;
        let samples = mpc.end_sample().unwrap_or(0);
        Ok(Experiment {
            simulated: Simulated::Plant(plant),
            config: config.resolved(&settings),
            mpc,
            samples,
            disturbances,
            wiring,
            x0: None,
        })
    }

    /// An experiment of `samples` samples from `x0` on `simulated`, with the controller
    /// already built from `settings`: the open-ended mode's constructor
    /// ([`Experiment::open_ended`]).
    pub(super) fn assemble(
        simulated: Simulated,
        config: &ExperimentConfig,
        mpc: Mpc,
        disturbances: DisturbanceSeries,
        x0: Vec<f64>,
        samples: u32,
    ) -> Result<Self, ExperimentError> {
        let plant = simulated.as_dyn();
        let measured = check_states_match(mpc.model(), plant)?;
        let mut wiring = Wiring::new(&mpc, plant, &disturbances)?;
        wiring.measured = measured;
        let config = config.resolved(mpc.settings());
        Ok(Experiment {
            simulated,
            config,
            mpc,
            samples,
            disturbances,
            wiring,
            x0: Some(x0),
        })
    }

    /// The checked spec.
    pub fn spec(&self) -> &Spec {
        self.mpc.spec()
    }

    /// The settings, the `[mpc]` table as the controller got it (the shorthand expanded on
    /// the spec, the `[solver]` table in it).
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// The controller's settings.
    pub fn settings(&self) -> &MpcSettings {
        self.mpc.settings()
    }

    /// What the experiment simulates: a plant file or preset, or a user's model itself.
    pub fn simulated(&self) -> &Simulated {
        &self.simulated
    }

    /// The plant file or preset it simulates; `None` when it simulates a model.
    pub fn plant(&self) -> Option<&Plant> {
        match &self.simulated {
            Simulated::Plant(p) => Some(p),
            Simulated::Model(_) => None,
        }
    }

    /// The controller, with an empty history.
    pub fn controller(&self) -> &Mpc {
        &self.mpc
    }

    /// The disturbances of the plant and the forecast.
    pub fn disturbances(&self) -> &DisturbanceSeries {
        &self.disturbances
    }

    /// The samples of a run: the last sample `K = end / h`, or the open-ended run's length.
    pub fn end_sample(&self) -> u32 {
        self.samples
    }

    /// The initial state the experiment was assembled with ([`Experiment::open_ended`]);
    /// `None` for one whose runs are each given theirs.
    pub fn x0(&self) -> Option<&[f64]> {
        self.x0.as_deref()
    }

    /// What the controller is given at sample `k` with the plant in state `x`: the state and
    /// the experiment's disturbances over the horizon.
    pub fn measurement(&self, k: u32, x: &[f64]) -> Result<Measurement, ExperimentError> {
        match self.wiring.measured {
            Measured::States => self.wiring.measurement(&self.disturbances, k, x),
            // Before the first plan the plant holds no input.
            Measured::Outputs => {
                let held = vec![0.0; self.wiring.plan_to_plant.len()];
                let y = self.simulated.as_dyn().outputs_of(x, &held);
                self.wiring.measurement(&self.disturbances, k, &y)
            }
        }
    }

    /// A record's inputs (the plant's order) in the controller's order, for
    /// [`Mpc::set_applied`].
    pub fn controller_inputs(&self, record: &StepRecord) -> Vec<f64> {
        self.wiring.plan_inputs(&record.u)
    }

    /// The first step of a closed loop from `x0`, without moving the plant: what the
    /// controller decides at sample 0. For benchmarks, and for callers that only want the
    /// decision.
    pub fn plan_first_step(&self, x0: &[f64]) -> Result<Decision, ExperimentError> {
        check_x0(self.simulated.as_dyn(), x0)?;
        let mut mpc = self.mpc.clone();
        Ok(mpc.plan(0, &self.measurement(0, x0)?)?)
    }

    /// Runs the closed loop from `x0` with no observer.
    pub fn run(&self, x0: &[f64]) -> Result<MpcOutcome, ExperimentError> {
        self.run_observed(x0, &mut ())
    }

    /// Runs the loop over its samples (or to the first step without a plan) from `x0`,
    /// reporting each step to `observer`.
    pub fn run_observed(
        &self,
        x0: &[f64],
        observer: &mut dyn Observer,
    ) -> Result<MpcOutcome, ExperimentError> {
        let mut mpc = self.mpc.clone();
        run_wired(
            &self.wiring,
            &mut mpc,
            self.simulated.as_dyn(),
            x0,
            &self.disturbances,
            self.samples,
            observer,
        )
    }

    /// Each requirement's verdict on the simulated plant: over the whole run when the spec
    /// mentions `end` (the controller has an end sample), else at every sample whose window
    /// fits in `trace`.
    pub fn verify(&self, trace: &ClosedLoopTrace) -> Result<Vec<SampleVerdict>, ExperimentError> {
        super::verify(self.spec(), trace, self.mpc.end_sample().is_none())
    }
}
