//! Validation of a [`Predictor`] against its plant: held-out trajectories under random
//! admissible inputs → [`Validation`] (output errors one period and one horizon ahead).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::data::Sampling;
use super::error::KoopmanError;
use super::predictor::{Predictor, Validation};
use crate::plant::{IntegratorOptions, Plant};

/// Held-out trajectories per validation.
pub const VALIDATION_TRAJECTORIES: usize = 20;
/// Periods per held-out trajectory (two MPC horizons, so that every trajectory gives
/// `VALIDATION_STEPS - VALIDATION_HORIZON + 1` horizon-long windows).
pub const VALIDATION_STEPS: usize = 20;
/// The long prediction horizon (periods): the paper's MPC horizon `N_p = 10`.
pub const VALIDATION_HORIZON: usize = 10;
/// The quantile of the absolute output error stored per depth ([`Validation::error_quantiles`]):
/// a predicted sample tightened by it holds on the plant in this share of the held-out windows.
pub const ERROR_QUANTILE: f64 = 0.95;
/// Added to the fit seed for the validation seed, so that held-out trajectories never reuse
/// the training draws.
pub const VALIDATION_SEED_OFFSET: u64 = 0x5eed_0f7a;

/// One held-out trajectory: states at every period and the inputs held over each.
struct HeldOut {
    states: Vec<Vec<f64>>,
    inputs: Vec<f64>,
}

/// Simulates the held-out trajectories: initial states and inputs drawn from `sampling`'s
/// distributions (inputs independently per period), seed `seed`.
fn held_out(plant: &Plant, sampling: &Sampling, seed: u64) -> Result<Vec<HeldOut>, KoopmanError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = plant.dim();
    let draws: Vec<(Vec<f64>, Vec<f64>)> = (0..VALIDATION_TRAJECTORIES)
        .map(|_| {
            let x0 = sampling.draw_state(&mut rng, n);
            let inputs = (0..VALIDATION_STEPS)
                .map(|_| sampling.draw_input(&mut rng))
                .collect();
            (x0, inputs)
        })
        .collect();
    let opts = IntegratorOptions::default();
    draws
        .into_par_iter()
        .map(|(x0, inputs)| {
            let schedule: Vec<(f64, f64)> = inputs.iter().map(|u| (*u, sampling.w0)).collect();
            let traj = plant.simulate(&x0, &schedule, sampling.period_s, &opts)?;
            Ok(HeldOut {
                states: traj.states,
                inputs,
            })
        })
        .collect()
}

/// Validates `predictor` against `plant` on held-out trajectories drawn like `sampling`'s
/// data with seed `seed` (see [`VALIDATION_SEED_OFFSET`]).
pub fn validate(
    predictor: &Predictor,
    plant: &Plant,
    sampling: &Sampling,
    seed: u64,
) -> Result<Validation, KoopmanError> {
    let trajectories = held_out(plant, sampling, seed)?;
    let row = predictor.output_row();
    let mut one = Vec::new();
    let mut long = Vec::new();
    let mut by_depth: Vec<Vec<f64>> = vec![Vec::new(); VALIDATION_HORIZON];
    for t in &trajectories {
        for (k, start) in t.states.iter().enumerate().take(VALIDATION_STEPS) {
            let mut z = predictor.lift(start)?;
            for (j, u) in t.inputs.iter().skip(k).take(VALIDATION_HORIZON).enumerate() {
                z = predictor.step(&z, *u, sampling.w0);
                let Some(truth) = t.states.get(k + j + 1) else {
                    break;
                };
                let err = row.dot(&z) - plant.output_of(truth);
                if let Some(d) = by_depth.get_mut(j) {
                    d.push(err.abs());
                }
                if j == 0 {
                    one.push(err);
                }
                if j + 1 == VALIDATION_HORIZON {
                    long.push(err);
                }
            }
        }
    }
    let rms = |e: &[f64]| (e.iter().map(|v| v * v).sum::<f64>() / (e.len().max(1) as f64)).sqrt();
    let max = |e: &[f64]| e.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    Ok(Validation {
        trajectories: VALIDATION_TRAJECTORIES,
        steps: VALIDATION_STEPS,
        seed,
        horizon: VALIDATION_HORIZON,
        one_step_rms: rms(&one),
        one_step_max: max(&one),
        horizon_rms: rms(&long),
        horizon_max: max(&long),
        error_quantile: Some(ERROR_QUANTILE),
        error_quantiles: by_depth
            .iter_mut()
            .map(|e| nearest_rank(e, ERROR_QUANTILE))
            .collect(),
    })
}

/// The nearest-rank `q`-quantile of `values` (sorted in place; 0 when empty).
fn nearest_rank(values: &mut [f64], q: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        return 0.0;
    }
    let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
    values.get(rank - 1).copied().unwrap_or(0.0)
}
