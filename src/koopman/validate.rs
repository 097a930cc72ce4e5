//! Validation of a [`Predictor`]: held-out trajectories of its plant under the paper's
//! random inputs, or held-out episodes of the data → [`Validation`] (output errors per
//! prediction depth: RMS, maximum and the 95 % quantile).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use nalgebra::DVector;

use super::data::{Sampling, Transitions};
use super::delay::History;
use super::error::KoopmanError;
use super::predictor::{OutputErrors, Predictor, Validation};
use super::samples::SampleRows;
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
    // The headline output of a `Validation`, as `validate_episodes` picks it: the
    // predictor's first output map (its first state without one), compared with the same
    // map of the plant's true state.
    let (row, weights) = checked_outputs(predictor).into_iter().next().map_or_else(
        || (DVector::zeros(predictor.dim()), Vec::new()),
        |c| (c.row, c.weights),
    );
    let mut one = Vec::new();
    let mut long = Vec::new();
    let mut by_depth: Vec<Vec<f64>> = vec![Vec::new(); VALIDATION_HORIZON];
    for t in &trajectories {
        for (k, start) in t.states.iter().enumerate().take(VALIDATION_STEPS) {
            let mut z = predictor.lift(start)?;
            for (j, u) in t.inputs.iter().skip(k).take(VALIDATION_HORIZON).enumerate() {
                z = predictor.step(&z, &[*u], &[sampling.w0])?;
                let Some(truth) = t.states.get(k + j + 1) else {
                    break;
                };
                let actual: f64 = weights.iter().zip(truth).map(|(c, x)| c * x).sum();
                let err = row.dot(&z) - actual;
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
        outputs: Vec::new(),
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

/// One validated output: its name and unit, its row over the lifted state, and its weights
/// over the measured state.
struct Checked {
    name: String,
    unit: String,
    row: DVector<f64>,
    weights: Vec<f64>,
}

/// The outputs validated: the predictor's output maps, or its states if it has none.
fn checked_outputs(predictor: &Predictor) -> Vec<Checked> {
    let maps = predictor.output_maps();
    if maps.is_empty() {
        let n = predictor.state_dim();
        let c = predictor.c();
        return predictor
            .lifting()
            .states
            .iter()
            .enumerate()
            .map(|(i, q)| Checked {
                name: q.name.clone(),
                unit: q.unit.clone(),
                row: c.row(i).transpose(),
                weights: (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect(),
            })
            .collect();
    }
    maps.iter()
        .zip(predictor.output_rows())
        .map(|(o, row)| Checked {
            name: o.name.clone(),
            unit: o.unit.clone(),
            row,
            weights: o.coefficients.clone(),
        })
        .collect()
}

/// Validates `predictor` on the held-out episodes `held_out` (transitions of consecutive
/// samples): from every sample of every episode the predictor is lifted and run open loop
/// with the recorded inputs and disturbances for up to [`VALIDATION_HORIZON`] periods (not
/// past the episode's end), and each output's prediction error is collected per depth.
/// `seed` is recorded (the design's seed, 0 for a log).
pub fn validate_episodes(
    predictor: &Predictor,
    held_out: &Transitions,
    seed: u64,
) -> Result<Validation, KoopmanError> {
    let outputs = checked_outputs(predictor);
    // errors[output][depth]
    let mut errors: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); VALIDATION_HORIZON]; outputs.len()];
    let depth = predictor
        .observables()
        .delays
        .as_ref()
        .map_or(0, |d| d.depth);
    let mut longest = 0;
    let mut start = 0;
    let len = held_out.len();
    while start < len {
        let episode = held_out.episode.get(start).copied().unwrap_or(0);
        let end = (start..len)
            .find(|&k| held_out.episode.get(k) != Some(&episode))
            .unwrap_or(len);
        longest = longest.max(end - start);
        for k in start..end {
            // A delay dictionary lifts with the episode's past, so starts need `depth` of it.
            if k - start < depth {
                continue;
            }
            let Some(x0) = held_out.x0.get(k) else { break };
            let mut z = if depth == 0 {
                predictor.lift(x0)?
            } else {
                let past = |list: &SampleRows| -> Vec<Vec<f64>> {
                    (1..=depth)
                        .filter_map(|j| list.get(k - j).map(<[f64]>::to_vec))
                        .collect()
                };
                let (xs, us) = (past(&held_out.x0), past(&held_out.u));
                predictor.lift_with_history(
                    x0,
                    History {
                        states: &xs,
                        inputs: &us,
                    },
                )?
            };
            for j in 0..VALIDATION_HORIZON.min(end - k) {
                let (Some(u), Some(w), Some(truth)) = (
                    held_out.u.get(k + j),
                    held_out.w.get(k + j),
                    held_out.x1.get(k + j),
                ) else {
                    break;
                };
                z = predictor.step(&z, u, w)?;
                for (o, per_depth) in outputs.iter().zip(errors.iter_mut()) {
                    let actual: f64 = o.weights.iter().zip(truth).map(|(c, x)| c * x).sum();
                    if let Some(d) = per_depth.get_mut(j) {
                        d.push(o.row.dot(&z) - actual);
                    }
                }
            }
        }
        start = end;
    }
    let rms = |e: &[f64]| (e.iter().map(|v| v * v).sum::<f64>() / (e.len().max(1) as f64)).sqrt();
    let max = |e: &[f64]| e.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let per_output: Vec<OutputErrors> = outputs
        .iter()
        .zip(&errors)
        .map(|(o, by_depth)| OutputErrors {
            name: o.name.clone(),
            unit: o.unit.clone(),
            rms: by_depth.iter().map(|e| rms(e)).collect(),
            quantile: by_depth
                .iter()
                .map(|e| {
                    let mut abs: Vec<f64> = e.iter().map(|v| v.abs()).collect();
                    nearest_rank(&mut abs, ERROR_QUANTILE)
                })
                .collect(),
        })
        .collect();
    let first = errors.first();
    let at =
        |depth: usize| -> &[f64] { first.and_then(|d| d.get(depth)).map_or(&[], Vec::as_slice) };
    Ok(Validation {
        trajectories: held_out.episodes(),
        steps: longest,
        seed,
        horizon: VALIDATION_HORIZON,
        one_step_rms: rms(at(0)),
        one_step_max: max(at(0)),
        horizon_rms: rms(at(VALIDATION_HORIZON - 1)),
        horizon_max: max(at(VALIDATION_HORIZON - 1)),
        error_quantile: Some(ERROR_QUANTILE),
        error_quantiles: per_output
            .first()
            .map(|o| o.quantile.clone())
            .unwrap_or_default(),
        outputs: per_output,
    })
}
