//! Projected gradient ascent on the smooth robustness: a [`Tape`] and the input box → the
//! inputs with the best robustness found ([`Ascent`]), at increasing sharpness.

use std::time::Instant;

use super::smooth::Tape;

/// The first sharpness, in units of `1 / scale` where `scale` is the spread of the
/// predicates' values at the initial inputs: at `k = 1 / scale` a soft `min` mixes every
/// operand, so the first level sees every predicate (which region to go to).
const SHARPNESS_START: f64 = 1.0;

/// Each level multiplies the sharpness by this.
const SHARPNESS_GROWTH: f64 = 4.0;

/// Levels of sharpness: `1 .. 4^6` in units of `1 / scale`. At the last level the soft
/// `min` of two operands a hundredth of `scale` apart weighs them about `1 : e^-41`: the
/// hard robustness for every purpose of a start.
const SHARPNESS_LEVELS: u32 = 7;

/// Gradient steps per sharpness level.
const STEPS_PER_LEVEL: usize = 60;

/// The first step of a level, as a fraction of each input's range (the largest coordinate of
/// the scaled gradient moves this far).
const INITIAL_STEP: f64 = 0.25;

/// A level ends when its step falls below this fraction of the inputs' ranges: no move that
/// small changes which region a trajectory reaches.
const MIN_STEP: f64 = 1e-4;

/// An accepted step grows by this factor, a rejected one shrinks by its inverse squared.
const STEP_GROWTH: f64 = 1.5;

/// The width given to an input without a finite declared range: steps in its own unit.
const UNBOUNDED_INPUT_WIDTH: f64 = 1.0;

/// The outcome of [`ascend`].
#[derive(Clone, Debug)]
pub(crate) struct Ascent {
    /// The inputs with the best hard robustness seen (ranges included).
    pub u: Vec<f64>,
    /// Their hard robustness.
    pub robustness: f64,
}

/// Projected gradient ascent on the smooth robustness over the box `bounds`, from the box's
/// centre (0 for an unbounded input), at increasing sharpness, each level from the previous
/// level's point. Steps are taken in coordinates scaled by each input's range and normalised
/// by the largest scaled gradient coordinate; a step that does not increase the smooth value
/// is retried shorter. Deterministic; it stops early at `deadline`.
pub(crate) fn ascend(tape: &Tape, bounds: &[(f64, f64)], deadline: Instant) -> Ascent {
    let width: Vec<f64> = bounds
        .iter()
        .map(|&(lo, hi)| {
            if lo.is_finite() && hi.is_finite() {
                hi - lo
            } else {
                UNBOUNDED_INPUT_WIDTH
            }
        })
        .collect();
    let project = |j: usize, v: f64| {
        let (lo, hi) = bounds
            .get(j)
            .copied()
            .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        v.clamp(lo, hi)
    };
    let mut u: Vec<f64> = bounds
        .iter()
        .enumerate()
        .map(|(j, &(lo, hi))| {
            if lo.is_finite() && hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                project(j, 0.0)
            }
        })
        .collect();
    u.resize(tape.dim, 0.0);
    let mut values = Vec::with_capacity(tape.len());
    let mut adjoint = Vec::with_capacity(tape.len());
    let mut grad = vec![0.0; tape.dim];
    let spread = tape.spread(&u);
    let scale = if spread.is_finite() && spread > 0.0 {
        spread
    } else {
        1.0
    };
    let mut best_u = u.clone();
    let mut best = tape.forward(&u, f64::INFINITY, &mut values);
    let mut k = SHARPNESS_START / scale;
    for _ in 0..SHARPNESS_LEVELS {
        if Instant::now() >= deadline {
            break;
        }
        let mut value = tape.forward(&u, k, &mut values);
        let mut step = INITIAL_STEP;
        let mut steps = 0;
        while steps < STEPS_PER_LEVEL
            && step >= MIN_STEP
            && value.is_finite()
            && Instant::now() < deadline
        {
            tape.backward(&values, k, &mut adjoint, &mut grad);
            let largest = grad
                .iter()
                .zip(&width)
                .map(|(g, w)| (g * w).abs())
                .fold(0.0, f64::max);
            if !(largest > 0.0 && largest.is_finite()) {
                break;
            }
            // Shorter steps until one increases the smooth value (or the step is too small).
            loop {
                steps += 1;
                let trial: Vec<f64> = u
                    .iter()
                    .zip(grad.iter().zip(&width))
                    .enumerate()
                    .map(|(j, (&x, (g, w)))| project(j, x + step * w * (g * w) / largest))
                    .collect();
                let v = tape.forward(&trial, k, &mut values);
                if v > value {
                    u = trial;
                    value = v;
                    step *= STEP_GROWTH;
                    break;
                }
                step /= STEP_GROWTH * STEP_GROWTH;
                if step < MIN_STEP || steps >= STEPS_PER_LEVEL {
                    // Leave `values` at the accepted point for the caller's next gradient.
                    value = tape.forward(&u, k, &mut values);
                    break;
                }
            }
        }
        let hard = tape.forward(&u, f64::INFINITY, &mut values);
        if hard > best {
            best = hard;
            best_u.clone_from(&u);
        }
        k *= SHARPNESS_GROWTH;
    }
    Ascent {
        u: best_u,
        robustness: best,
    }
}
