//! Experiment configuration: TOML text → [`ExperimentConfig`] (defaults are the paper's) →
//! the core's [`MpcSettings`].
//!
//! Every field has a default, so an empty file (or no file at all) is the paper's setup of
//! Section 4.2: h = 60 s, Np = 10, Q = 1, R = 10, end = 1200 s, x0 = 15 degC in every component,
//! w = 10 degC, the `reconstructed` plant, the paper's 16 observables, u in [0, 26.5] kW.
//! `configs/paper.toml` is the documented example; `docs/experiments.md` explains each key.
//!
//! The `[mpc]` table is the core's [`MpcSettings`] ([`MpcTable`], `mpc_table.rs`), with a
//! scalar shorthand (`q`, `r`, `reference`, `u_min`, `u_max`) that expands against the spec
//! here ([`ExperimentConfig::mpc_settings`]).

mod mpc_table;

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::ExperimentError;
use crate::hir::{Role, Spec};
use crate::model::FileSyntaxError;
pub use crate::mpc::settings::Deadline;
pub use crate::mpc::settings::{
    CostKind, DEFAULT_EXACT_TOLERANCE, InfeasibilityPolicy, SolverBackend, SolverSettings,
};
use crate::mpc::settings::{InputCost, InputLimit, MpcSettings, OutputCost};
pub use mpc_table::{MpcTable, PAPER_END_S};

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
    /// Receding-horizon controller settings: the core's, with the file's shorthand.
    pub mpc: MpcTable,
    /// The simulated plant and its initial condition.
    pub plant: PlantSettings,
    /// Where the linear predictor comes from.
    pub predictor: PredictorSettings,
    /// MILP solver settings.
    pub solver: SolverSettings,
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

    /// The controller settings of the paper's experiment for `spec`: the file's settings,
    /// with the paper's cost `Q (y - reference)^2 + R u^2` on the spec's first output and
    /// every input where the file gives no such term (the shorthand `q`, `r` and
    /// `reference`, or the paper's 1, 10 and 40 degC), the shorthand's input bounds, and the
    /// `[solver]` table.
    pub fn mpc_settings(&self, spec: &Spec) -> MpcSettings {
        let sh = &self.mpc;
        self.settings_with_cost(
            spec,
            Some(sh.q.unwrap_or(PAPER_Q)),
            Some(sh.reference.unwrap_or(PAPER_REFERENCE)),
            Some(sh.r.unwrap_or(PAPER_R)),
        )
    }

    /// The controller settings for a user's own model: as [`ExperimentConfig::mpc_settings`],
    /// but with no end time and none of the paper's defaults. The shorthand gives an output
    /// term only with a `reference` (weight `q`, or 1) and an input term only with `r`; the
    /// inputs are bounded by the spec's declared ranges (and `u_min`, `u_max` if given).
    pub fn user_model_settings(&self, spec: &Spec) -> MpcSettings {
        let mut settings = self.own_cost_settings(spec);
        settings.end_s = None;
        settings
    }

    /// The settings of a closed loop to `end_s` on a plant that is not the paper's: the
    /// file's cost only, as [`ExperimentConfig::user_model_settings`], with the end time.
    pub fn own_cost_settings(&self, spec: &Spec) -> MpcSettings {
        let sh = &self.mpc;
        let q = sh.reference.map(|_| sh.q.unwrap_or(1.0));
        self.settings_with_cost(spec, q, sh.reference, sh.r)
    }

    /// The file's settings with the shorthand expanded on `spec`: the output term
    /// `(q, reference)` on the first output unless the file lists output terms, the input
    /// term `r` on every input unless it lists input terms, `u_min` and `u_max` on every
    /// input (the declared range where one is absent) unless it lists input limits. (The
    /// file cannot give both forms of a term: [`MpcTable`] refuses that.)
    fn settings_with_cost(
        &self,
        spec: &Spec,
        q: Option<f64>,
        reference: Option<f64>,
        r: Option<f64>,
    ) -> MpcSettings {
        let sh = &self.mpc;
        let mut settings = self.mpc.settings.clone();
        let first_output = spec.signals.iter().find(|s| s.role == Role::Output);
        let inputs = || spec.signals.iter().filter(|s| s.role == Role::Input);
        if settings.cost.outputs.is_empty() {
            settings.cost.outputs = q
                .zip(reference)
                .and_then(|(weight, reference)| {
                    first_output.map(|s| OutputCost {
                        signal: s.name.clone(),
                        weight,
                        reference,
                    })
                })
                .into_iter()
                .collect();
        }
        if settings.cost.inputs.is_empty()
            && let Some(weight) = r
        {
            settings.cost.inputs = inputs()
                .map(|s| InputCost {
                    input: s.name.clone(),
                    weight,
                })
                .collect();
        }
        if settings.input_limits.is_empty() && (sh.u_min.is_some() || sh.u_max.is_some()) {
            settings.input_limits = inputs()
                .map(|s| InputLimit {
                    input: s.name.clone(),
                    lo: sh
                        .u_min
                        .or(s.range.map(|r| r.lo))
                        .unwrap_or(f64::NEG_INFINITY),
                    hi: sh.u_max.or(s.range.map(|r| r.hi)).unwrap_or(f64::INFINITY),
                })
                .collect();
        }
        // The harness judges the whole plant trace offline (verify.rs).
        settings.monitor = false;
        settings.solver = self.solver.clone();
        settings
    }

    /// This config with its `[mpc]` table resolved to `settings` (what a run used): the
    /// shorthand expanded, so that a summary shows every term by signal, and reading the
    /// printed table back gives the same settings.
    pub fn resolved(&self, settings: &MpcSettings) -> ExperimentConfig {
        let mut resolved = self.clone();
        resolved.mpc.settings = settings.clone();
        let m = &mut resolved.mpc;
        (m.q, m.r, m.reference, m.u_min, m.u_max) = (None, None, None, None, None);
        resolved
    }

    /// The configuration as TOML text (for `summary.json` and `--print-config`).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks the values that TOML types cannot: positivity, finite bounds, ordering.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        let m = &self.mpc.settings;
        let sh = &self.mpc;
        let bad = |key: &'static str, why: &'static str| {
            Err(ExperimentError::ConfigValue { key, reason: why })
        };
        if m.horizon == 0 {
            return bad("mpc.horizon", "must be at least 1");
        }
        if !m.end_s.is_none_or(|t| t.is_finite() && t > 0.0) {
            return bad("mpc.end_s", "must be a positive number of seconds");
        }
        let weight_ok = |w: Option<f64>| {
            w.is_none_or(|w| w.is_finite() && (0.0..=MAX_SETTING_MAGNITUDE).contains(&w))
        };
        if !weight_ok(sh.q) {
            return bad(
                "mpc.q",
                "must be a finite, non-negative weight of at most 1e15",
            );
        }
        if !weight_ok(sh.r) {
            return bad(
                "mpc.r",
                "must be a finite, non-negative weight of at most 1e15",
            );
        }
        let bound_ok = |b: Option<f64>| b.is_none_or(f64::is_finite);
        if !(bound_ok(sh.u_min) && bound_ok(sh.u_max))
            || sh.u_min.zip(sh.u_max).is_some_and(|(lo, hi)| lo > hi)
        {
            return bad(
                "mpc.u_min / mpc.u_max",
                "need finite bounds with u_min <= u_max",
            );
        }
        let tolerance = m.cost.exact_tolerance.0;
        if !(tolerance.is_finite() && tolerance > 0.0) {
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
        if !m.cost.rates.iter().all(|c| weight_ok(Some(c.weight))) {
            return bad(
                "mpc.rates / mpc.cost.rates",
                "rate weights must be finite and non-negative, at most 1e15",
            );
        }
        if !m
            .rate_limits
            .iter()
            .all(|l| l.max.is_finite() && l.max > 0.0 && l.max <= MAX_SETTING_MAGNITUDE)
        {
            return bad(
                "mpc.max_moves / mpc.rate_limits",
                "each largest move must be a positive number of the input's unit, at most 1e15",
            );
        }
        let sane = |v: f64| v.is_finite() && v.abs() <= MAX_SETTING_MAGNITUDE;
        if !sh.reference.is_none_or(sane) {
            return bad(
                "mpc.reference",
                "must be a finite number of magnitude at most 1e15",
            );
        }
        // The per-signal terms are held to the shorthand's limits: a weight or a reference
        // beyond them overflows the squares of the cost.
        if !m
            .cost
            .outputs
            .iter()
            .all(|o| weight_ok(Some(o.weight)) && sane(o.reference))
        {
            return bad(
                "mpc.cost.outputs",
                "need finite, non-negative weights and references of magnitude at most 1e15",
            );
        }
        if !m.cost.inputs.iter().all(|c| weight_ok(Some(c.weight))) {
            return bad(
                "mpc.cost.inputs",
                "need finite, non-negative weights of at most 1e15",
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
mod tests;
