//! The recent past a delay-embedded predictor lifts with (Korda and Mezic's delay
//! coordinates): the measured states and applied inputs of the last `D` samples, from the
//! controller's history → a [`History`] for [`crate::koopman::Lifting::lift_with_history`].
//!
//! For the first `D` samples of a run the past does not exist. It is filled as a plant at rest
//! before the run: the earliest measured state held, and each input at the value the closed
//! loop holds before the first plan, 0, clipped to the input's bounds. The prediction of those
//! samples is then exact only for a plant that was at rest; it is corrected from sample `D` on.

use nalgebra::DVector;

use crate::koopman::History;
use crate::mpc::error::MpcError;

use super::Mpc;

impl Mpc {
    /// The model's state for the measured state `x` at the next sample: `psi(x)`, or for a
    /// predictor with delayed observables `psi(x, past)` with the past from the history.
    pub(super) fn lift(&self, x: &[f64]) -> Result<DVector<f64>, MpcError> {
        let delayed = self
            .model
            .lifting()
            .and_then(|l| l.dictionary.delays.as_ref().map(|d| (l, d.depth)));
        let lifted = match delayed {
            Some((lifting, depth)) => {
                let (states, inputs) = self.recent_past(x, depth);
                lifting.lift_with_history(
                    x,
                    History {
                        states: &states,
                        inputs: &inputs,
                    },
                )
            }
            None => self.model.lift(x),
        };
        lifted.map_err(|source| MpcError::Lift { source })
    }

    /// The measured states and the model's input vectors `1 ..= depth` samples before the
    /// next one, the most recent first, filled as the module says where the run is younger.
    fn recent_past(&self, x: &[f64], depth: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let past = &self.history.past_states;
        let states = (1..=depth)
            .map(|j| {
                past.len()
                    .checked_sub(j)
                    .and_then(|i| past.get(i))
                    .or(past.first())
                    .map_or_else(|| x.to_vec(), Clone::clone)
            })
            .collect();
        let width = self.model.linear().signals().inputs.len();
        let next = self.history.next as usize;
        let inputs = (1..=depth)
            .map(|j| {
                let mut u = vec![0.0; width];
                for (b, applied) in self.binding.inputs.iter().zip(&self.history.applied) {
                    let at_rest = 0.0_f64.clamp(b.bounds.0, b.bounds.1);
                    let value = next
                        .checked_sub(j)
                        .and_then(|i| applied.get(i))
                        .copied()
                        .unwrap_or(at_rest);
                    if let Some(slot) = u.get_mut(b.model) {
                        *slot = value;
                    }
                }
                u
            })
            .collect();
        (states, inputs)
    }
}
