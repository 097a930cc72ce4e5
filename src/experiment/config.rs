//! Experiment configuration: TOML text → [`ExperimentConfig`] (defaults are the paper's) →
//! the core's [`MpcSettings`].
//!
//! Every field has a default, so an empty file (or no file at all) is the paper's setup of
//! Section 4.2: h = 60 s, Np = 10, Q = 1, R = 10, end = 1200 s, x0 = 15 degC in every component,
//! w = 10 degC, the `reconstructed` plant, the paper's 16 observables, u in [0, 26.5] kW.
//! `configs/paper.toml` is the documented example; `docs/experiments.md` explains each key.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::ExperimentError;
use crate::hir::{Role, Spec};
use crate::model::FileSyntaxError;
pub use crate::mpc::settings::Deadline;
pub use crate::mpc::settings::{
    CostKind, DEFAULT_EXACT_TOLERANCE, InfeasibilityPolicy, SolverBackend, SolverSettings,
};
use crate::mpc::settings::{
    CostSettings, InputCost, InputLimit, MpcSettings, OutputCost, RateLimit, Tolerance,
};

/// The paper's reference temperature of the cost, degC (Eq. 14).
pub const PAPER_REFERENCE: f64 = 40.0;
/// The largest magnitude of a reference or a disturbance value in a config: the cost squares
/// the reference (1e300 would overflow), and the solvers take 1e20 as infinite (HiGHS's
/// `infinite_bound`); 1e15 is far above any physical value in any unit and keeps squares and
/// solver data finite and meaningful.
pub const MAX_SETTING_MAGNITUDE: f64 = 1e15;

/// The paper's output weight `Q` (Section 4.2).
pub const PAPER_Q: f64 = 1.0;
/// The paper's input weight `R` (Section 4.2).
pub const PAPER_R: f64 = 10.0;

/// A complete experiment: controller, plant, predictor and solver settings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Receding-horizon controller settings.
    pub mpc: ControllerConfig,
    /// The simulated plant and its initial condition.
    pub plant: PlantSettings,
    /// Where the linear predictor comes from.
    pub predictor: PredictorSettings,
    /// MILP solver settings.
    pub solver: SolverSettings,
}

/// Receding-horizon controller settings of an experiment (the `[mpc]` table); the core's
/// [`MpcSettings`] come from them ([`ExperimentConfig::mpc_settings`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Prediction horizon `Np`, in samples.
    pub horizon: usize,
    /// Final time of the closed loop, seconds (the spec's `end`).
    pub end_s: f64,
    /// Output weight `Q` of the cost; absent = the paper's 1 in the paper's experiment, 1 with
    /// a `reference` on a user's model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<f64>,
    /// Input weight `R` of the cost; absent = the paper's 10 in the paper's experiment, no
    /// input term on a user's model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<f64>,
    /// Output reference of the cost, in the output's unit; absent = the paper's 40 degC in the
    /// paper's experiment, no output term on a user's model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<f64>,
    /// Lower input bound, in the input's unit, intersected with the spec's declared range;
    /// absent = the declared range alone.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_min: Option<f64>,
    /// Upper input bound, as `u_min`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_max: Option<f64>,
    /// The cost: the paper's quadratic J solved exactly, or its l1 counterpart.
    pub cost: CostKind,
    /// Relative tolerance of the exact quadratic cost: the plan's true J is within this
    /// fraction (of `max(1, J)`) of a proven lower bound (branch and bound prunes with it,
    /// outer approximation stops when the MILP lower bound is this close).
    pub exact_tolerance: f64,
    /// What to do when the MILP of a step is infeasible. The default is `soften`: on the
    /// paper's setup the MILP of step 4 is infeasible by a fraction of a millikelvin (see
    /// `docs/experiments.md`), and stopping there would leave no closed loop to look at.
    pub policy: InfeasibilityPolicy,
    /// Robustness margin, in the output's unit: output predicates are tightened by this much.
    pub margin: f64,
    /// Growth of the tightening with the prediction depth, in the output's unit per sample: the
    /// output predicates at predicted sample `k + i` are tightened by `margin + margin_growth * i`
    /// (robust MPC's constraint tightening; at the next step the same sample is tightened by one
    /// step less, so slack appears as the plan is re-solved). `0` = a constant margin.
    pub margin_growth: f64,
    /// Tighten each predicted sample by the predictor's validated error quantile at its
    /// depth (`--margin auto`; [`MpcSettings::margin_per_depth`]), on top of `margin` and
    /// `margin_growth`.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub margin_auto: bool,
    /// The per-depth tightening (output unit, depth 1 first); filled from the predictor by
    /// `margin_auto`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub margin_per_depth: Vec<f64>,
    /// A per-step deadline (`deadline = { seconds = 0.05 }` or `{ relaxations = 4 }`); absent
    /// = none. What a step applies when it comes: [`MpcSettings::deadline`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deadline: Option<Deadline>,
    /// The input applied when a deadline leaves nothing better, one per spec input; absent =
    /// chosen by the monitor ([`MpcSettings::safe_input`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safe_input: Option<Vec<f64>>,
    /// Rate penalties on input moves by input name (do-mpc's `rterm`,
    /// `rates = { q1 = 0.5 }`): `weight * (u(k+i) - u(k+i-1))^2` in the cost at every planned
    /// sample ([`crate::mpc::CostSettings::rates`]).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub rates: BTreeMap<String, f64>,
    /// Rate limits by input name (`max_moves = { q1 = 1.0 }`): `|u(k) - u(k-1)|` at most this
    /// per sample, in the input's unit ([`MpcSettings::rate_limits`]).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub max_moves: BTreeMap<String, f64>,
    /// Time-varying references of tracked outputs (do-mpc's `tvp` for setpoints): a CSV file,
    /// as `stlc mpc --references` takes it (relative to the working directory, as the other
    /// paths of the file); the flag replaces it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub references: Option<String>,
}

/// The plant that is simulated in the loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantSettings {
    /// A preset name (`reconstructed`, `table-a`) or a path to a plant file; absent = the
    /// paper's `reconstructed` plant, or with a user's model (`stlc mpc --model`) the model
    /// itself, simulated exactly.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Initial state: one value for every component, or one per component; absent = the
    /// paper's 15 degC in every component (a user's model needs one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x0: Option<InitialState>,
    /// Constant disturbance (outside temperature), in the disturbance's unit.
    pub w: f64,
}

/// Where the linear predictor comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PredictorSettings {
    /// A predictor file (from `stlc fit`); `None` fits the default Koopman predictor in-process.
    pub file: Option<String>,
    /// Number of EDMD samples of the in-process fit.
    pub samples: usize,
    /// Seed of the in-process fit.
    pub seed: u64,
}

/// An initial plant state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a number (every component) or a list of numbers (one per component)"
)]
pub enum InitialState {
    /// The same value in every component.
    Uniform(f64),
    /// One value per component.
    PerComponent(Vec<f64>),
}

impl InitialState {
    /// The state vector for a plant with `n` components.
    pub fn resolve(&self, n: usize) -> Result<Vec<f64>, ExperimentError> {
        match self {
            InitialState::Uniform(v) => Ok(vec![*v; n]),
            InitialState::PerComponent(v) if v.len() == n => Ok(v.clone()),
            InitialState::PerComponent(v) => Err(ExperimentError::InitialStateLength {
                expected: n,
                found: v.len(),
            }),
        }
    }

    /// The state vector for `plant`, checked against the ranges its file declares (see
    /// [`crate::plant::Plant::check_state`]).
    pub fn resolve_for(&self, plant: &crate::plant::Plant) -> Result<Vec<f64>, ExperimentError> {
        let x0 = self.resolve(plant.dim())?;
        plant
            .check_state(&x0)
            .map_err(|e| ExperimentError::InitialStateRange(Box::new(e)))?;
        Ok(x0)
    }
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            horizon: 10,
            end_s: 1200.0,
            q: None,
            r: None,
            reference: None,
            u_min: None,
            u_max: None,
            cost: CostKind::Exact,
            exact_tolerance: DEFAULT_EXACT_TOLERANCE,
            policy: InfeasibilityPolicy::Soften,
            margin: 0.0,
            margin_growth: 0.0,
            margin_auto: false,
            margin_per_depth: Vec::new(),
            deadline: None,
            safe_input: None,
            rates: BTreeMap::new(),
            max_moves: BTreeMap::new(),
            references: None,
        }
    }
}

impl Default for PlantSettings {
    fn default() -> Self {
        PlantSettings {
            name: None,
            x0: None,
            w: 10.0,
        }
    }
}

/// The paper's initial temperature of every component, degC (Section 4.2).
pub const PAPER_X0: f64 = 15.0;

impl PlantSettings {
    /// The plant to load: the configured one, or the paper's.
    pub fn name_or_paper(&self) -> &str {
        self.name.as_deref().unwrap_or(crate::plant::DEFAULT_PRESET)
    }

    /// The initial state: the configured one, or the paper's.
    pub fn x0_or_paper(&self) -> InitialState {
        self.x0.clone().unwrap_or(InitialState::Uniform(PAPER_X0))
    }
}

impl Default for PredictorSettings {
    fn default() -> Self {
        PredictorSettings {
            file: None,
            samples: 10_000,
            seed: 0,
        }
    }
}

impl ExperimentConfig {
    /// Parses TOML text; missing keys keep the paper's defaults, unknown keys are errors.
    pub fn from_toml(text: &str) -> Result<Self, ExperimentError> {
        Self::parse(text, "<text>")
    }

    fn parse(text: &str, origin: &str) -> Result<Self, ExperimentError> {
        let config: ExperimentConfig =
            toml::from_str(text).map_err(|e| ExperimentError::ConfigParse {
                path: origin.to_owned(),
                error: FileSyntaxError::toml(origin, text, e),
            })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and parses a TOML file.
    pub fn load(path: &Path) -> Result<Self, ExperimentError> {
        // A file that cannot be read keeps its stable code (`stlc::experiment::io`); one that
        // is not text is `stlc::io::not_utf8`.
        let text = crate::diag::read_text(path).map_err(|e| match e {
            crate::diag::TextFileError::Io { source, .. } => ExperimentError::Io {
                path: path.display().to_string(),
                source,
            },
            other => ExperimentError::Text(other),
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The controller settings of the paper's experiment for `spec`: the paper's cost
    /// `Q (y - reference)^2 + R u^2` on the spec's first output and every input (the file's
    /// `q`, `r` and `reference`, or the paper's 1, 10 and 40 degC), the input bounds, the end
    /// time, the policy, margins and solver.
    pub fn mpc_settings(&self, spec: &Spec) -> MpcSettings {
        let m = &self.mpc;
        self.settings_with_cost(
            spec,
            Some(m.q.unwrap_or(PAPER_Q)),
            Some(m.reference.unwrap_or(PAPER_REFERENCE)),
            Some(m.r.unwrap_or(PAPER_R)),
        )
    }

    /// The controller settings for a user's own model: as [`ExperimentConfig::mpc_settings`],
    /// but with no end time and none of the paper's defaults. The cost has an output term
    /// only where the file gives a `reference` (weight `q`, or 1) and an input term only where
    /// it gives `r`; the inputs are bounded by the spec's declared ranges (and `u_min`,
    /// `u_max` if given).
    pub fn user_model_settings(&self, spec: &Spec) -> MpcSettings {
        let mut settings = self.own_cost_settings(spec);
        settings.end_s = None;
        settings
    }

    /// The settings of a closed loop to `end_s` on a plant that is not the paper's: the
    /// file's cost only, as [`ExperimentConfig::user_model_settings`], with the end time.
    pub fn own_cost_settings(&self, spec: &Spec) -> MpcSettings {
        let m = &self.mpc;
        let q = m.reference.map(|_| m.q.unwrap_or(1.0));
        self.settings_with_cost(spec, q, m.reference, m.r)
    }

    fn settings_with_cost(
        &self,
        spec: &Spec,
        q: Option<f64>,
        reference: Option<f64>,
        r: Option<f64>,
    ) -> MpcSettings {
        let m = &self.mpc;
        let first_output = spec.signals.iter().find(|s| s.role == Role::Output);
        let inputs = spec.signals.iter().filter(|s| s.role == Role::Input);
        let output_cost = q.zip(reference).and_then(|(weight, reference)| {
            first_output.map(|s| OutputCost {
                signal: s.name.clone(),
                weight,
                reference,
            })
        });
        let input_cost = |weight: f64| {
            inputs.clone().map(move |s| InputCost {
                input: s.name.clone(),
                weight,
            })
        };
        let limits = (m.u_min.is_some() || m.u_max.is_some()).then(|| {
            inputs.clone().map(|s| InputLimit {
                input: s.name.clone(),
                lo: m
                    .u_min
                    .or(s.range.map(|r| r.lo))
                    .unwrap_or(f64::NEG_INFINITY),
                hi: m.u_max.or(s.range.map(|r| r.hi)).unwrap_or(f64::INFINITY),
            })
        });
        MpcSettings {
            horizon: m.horizon,
            end_s: Some(m.end_s),
            cost: CostSettings {
                kind: m.cost,
                exact_tolerance: Tolerance(m.exact_tolerance),
                outputs: output_cost.into_iter().collect(),
                inputs: r.map(input_cost).into_iter().flatten().collect(),
                rates: m
                    .rates
                    .iter()
                    .map(|(input, &weight)| InputCost {
                        input: input.clone(),
                        weight,
                    })
                    .collect(),
                reference_schedules: Vec::new(),
            },
            policy: m.policy,
            margin: m.margin,
            margin_growth: m.margin_growth,
            margin_per_depth: m.margin_per_depth.clone(),
            deadline: m.deadline,
            safe_input: m.safe_input.clone(),
            // The harness judges the whole plant trace offline (verify.rs).
            monitor: false,
            step_time_budget_s: None,
            input_limits: limits.into_iter().flatten().collect(),
            rate_limits: m
                .max_moves
                .iter()
                .map(|(input, &max)| RateLimit {
                    input: input.clone(),
                    max,
                })
                .collect(),
            solver: self.solver.clone(),
        }
    }

    /// The configuration as TOML text (for `summary.json` and `--print-config`).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks the values that TOML types cannot: positivity, finite bounds, ordering.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        let m = &self.mpc;
        let bad = |key: &'static str, why: &'static str| {
            Err(ExperimentError::ConfigValue { key, reason: why })
        };
        if m.horizon == 0 {
            return bad("mpc.horizon", "must be at least 1");
        }
        if !(m.end_s.is_finite() && m.end_s > 0.0) {
            return bad("mpc.end_s", "must be a positive number of seconds");
        }
        let weight_ok = |w: Option<f64>| {
            w.is_none_or(|w| w.is_finite() && (0.0..=MAX_SETTING_MAGNITUDE).contains(&w))
        };
        if !weight_ok(m.q) {
            return bad(
                "mpc.q",
                "must be a finite, non-negative weight of at most 1e15",
            );
        }
        if !weight_ok(m.r) {
            return bad(
                "mpc.r",
                "must be a finite, non-negative weight of at most 1e15",
            );
        }
        let bound_ok = |b: Option<f64>| b.is_none_or(f64::is_finite);
        if !(bound_ok(m.u_min) && bound_ok(m.u_max))
            || m.u_min.zip(m.u_max).is_some_and(|(lo, hi)| lo > hi)
        {
            return bad(
                "mpc.u_min / mpc.u_max",
                "need finite bounds with u_min <= u_max",
            );
        }
        if !(m.exact_tolerance.is_finite() && m.exact_tolerance > 0.0) {
            return bad("mpc.exact_tolerance", "must be positive");
        }
        if !(m.margin.is_finite() && m.margin >= 0.0) {
            return bad("mpc.margin", "must be finite and non-negative");
        }
        if !(m.margin_growth.is_finite() && m.margin_growth >= 0.0) {
            return bad("mpc.margin_growth", "must be finite and non-negative");
        }
        if let Some(Deadline::Seconds(t)) = m.deadline
            && !(t.is_finite() && t > 0.0)
        {
            return bad("mpc.deadline", "must be a positive number of seconds");
        }
        if !m.rates.values().all(|w| weight_ok(Some(*w))) {
            return bad(
                "mpc.rates",
                "rate weights must be finite and non-negative, at most 1e15",
            );
        }
        if !m
            .max_moves
            .values()
            .all(|v| v.is_finite() && *v > 0.0 && *v <= MAX_SETTING_MAGNITUDE)
        {
            return bad(
                "mpc.max_moves",
                "each largest move must be a positive number of the input's unit, at most 1e15",
            );
        }
        let sane = |v: f64| v.is_finite() && v.abs() <= MAX_SETTING_MAGNITUDE;
        if !m.reference.is_none_or(sane) {
            return bad(
                "mpc.reference",
                "must be a finite number of magnitude at most 1e15",
            );
        }
        if !sane(self.plant.w) {
            return bad(
                "plant.w",
                "must be a finite number of magnitude at most 1e15",
            );
        }
        let s = &self.solver;
        if !(s.time_limit_s.is_finite() && s.time_limit_s > 0.0) {
            return bad("solver.time_limit_s", "must be positive");
        }
        if !(s.mip_gap.is_finite() && s.mip_gap >= 0.0) {
            return bad("solver.mip_gap", "must be finite and non-negative");
        }
        if self.predictor.samples == 0 {
            return bad("predictor.samples", "must be at least 1");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_text_is_the_paper() {
        let c = ExperimentConfig::from_toml("").unwrap();
        assert_eq!(c, ExperimentConfig::default());
        assert_eq!(c.mpc.horizon, 10);
        assert_eq!(c.plant.x0_or_paper().resolve(6).unwrap(), vec![15.0; 6]);
    }

    #[test]
    fn round_trip() {
        let c = ExperimentConfig::default();
        assert_eq!(ExperimentConfig::from_toml(&c.to_toml()).unwrap(), c);
    }
}
