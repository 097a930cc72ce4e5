//! Time-delay observables: the values of chosen states and inputs `1 ..= depth` periods ago
//! (Korda and Mezic's delay embedding) → the entries a [`super::Dictionary`] appends last.
//! Lifting with them needs the recent past ([`History`]); in the data it is taken from the
//! preceding samples of the same episode.

use serde::{Deserialize, Serialize};

use super::error::{DataError, KoopmanError};

/// The deepest delay `delay:D` accepts (each period of delay adds one observable per delayed
/// signal).
pub const MAX_DELAY: usize = 20;

/// Delayed copies of chosen states and inputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Delays {
    /// How many periods back (1 ..= [`MAX_DELAY`]).
    pub depth: usize,
    /// Indices of the delayed states, in the states' order.
    pub states: Vec<usize>,
    /// Indices of the delayed inputs.
    pub inputs: Vec<usize>,
    /// Names of the delayed inputs (parallel to `inputs`), for the observables' names.
    pub input_names: Vec<String>,
}

/// The recent past a delay dictionary lifts with: entry `j` of each list is `j + 1` periods
/// ago (the most recent first); at least `depth` entries each.
#[derive(Clone, Copy, Debug)]
pub struct History<'a> {
    /// Past states.
    pub states: &'a [Vec<f64>],
    /// Past inputs (all of the model's, in order).
    pub inputs: &'a [Vec<f64>],
}

impl Delays {
    /// Parses `delay:D` (every state and input) or `delay:D:a,b` (the named states and
    /// inputs); `None` if `text` is not a delay part, `Some(Err)` with the bad name otherwise.
    pub(crate) fn parse(
        text: &str,
        states: &[String],
        inputs: &[String],
    ) -> Option<Result<Delays, String>> {
        let rest = text.strip_prefix("delay:")?;
        let (depth, names) = match rest.split_once(':') {
            Some((d, names)) => (d, Some(names)),
            None => (rest, None),
        };
        let depth = match depth.trim().parse::<usize>() {
            Ok(d) if (1..=MAX_DELAY).contains(&d) => d,
            _ => return Some(Err(depth.to_owned())),
        };
        let (mut s, mut u, mut un) = (Vec::new(), Vec::new(), Vec::new());
        match names {
            None => {
                s = (0..states.len()).collect();
                u = (0..inputs.len()).collect();
                un = inputs.to_vec();
            }
            Some(names) => {
                for name in names.split(',').map(str::trim) {
                    if let Some(i) = states.iter().position(|x| x == name) {
                        s.push(i);
                    } else if let Some(i) = inputs.iter().position(|x| x == name) {
                        u.push(i);
                        un.push(name.to_owned());
                    } else {
                        return Some(Err(name.to_owned()));
                    }
                }
            }
        }
        Some(Ok(Delays {
            depth,
            states: s,
            inputs: u,
            input_names: un,
        }))
    }

    /// Number of observables: `depth` times the delayed signals.
    pub fn len(&self) -> usize {
        self.depth * (self.states.len() + self.inputs.len())
    }

    /// True if nothing is delayed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Checks the indices against `n` states (from a file).
    pub(crate) fn check(&self, n: usize) -> Result<(), KoopmanError> {
        if !(1..=MAX_DELAY).contains(&self.depth)
            || self.states.iter().any(|i| *i >= n)
            || self.inputs.len() != self.input_names.len()
        {
            return Err(KoopmanError::DictionaryInvalid {
                problem: format!(
                    "has delays of depth {} over states {:?} of {n} (depth 1 to {MAX_DELAY})",
                    self.depth, self.states
                ),
            });
        }
        Ok(())
    }

    /// The delayed values, period by period (`k-1` first), states then inputs.
    pub(crate) fn values(&self, past: History<'_>) -> Result<Vec<f64>, KoopmanError> {
        let mut out = vec![0.0; self.len()];
        self.write(
            |j| past.states.get(j).map(Vec::as_slice),
            |j| past.inputs.get(j).map(Vec::as_slice),
            &mut out,
        )?;
        Ok(out)
    }

    /// [`Delays::values`] into `out` (`self.len()` entries) from the states and inputs
    /// `j + 1` periods ago (`state_ago(j)`, `input_ago(j)`), without allocating: the fit lifts
    /// every transition of its data this way, straight from where the data are held.
    pub(crate) fn write<'a>(
        &self,
        state_ago: impl Fn(usize) -> Option<&'a [f64]>,
        input_ago: impl Fn(usize) -> Option<&'a [f64]>,
        out: &mut [f64],
    ) -> Result<(), KoopmanError> {
        let short = |got: usize| -> KoopmanError {
            DataError::History {
                need: self.depth,
                got,
            }
            .into()
        };
        let mut slots = out.iter_mut();
        for j in 0..self.depth {
            let x = state_ago(j).ok_or_else(|| short(j))?;
            let u = input_ago(j).ok_or_else(|| short(j))?;
            for i in &self.states {
                let v = *x.get(*i).ok_or(KoopmanError::StateLength {
                    expected: i + 1,
                    got: x.len(),
                })?;
                if let Some(slot) = slots.next() {
                    *slot = v;
                }
            }
            for i in &self.inputs {
                let v = *u.get(*i).ok_or_else(|| DataError::SignalLength {
                    kind: super::error::SignalKind::Input,
                    expected: i + 1,
                    got: u.len(),
                })?;
                if let Some(slot) = slots.next() {
                    *slot = v;
                }
            }
        }
        Ok(())
    }

    /// Names of the observables (`x1[k-1]`, `u[k-2]`).
    pub(crate) fn names(&self, states: &[String]) -> Vec<String> {
        (1..=self.depth)
            .flat_map(|j| {
                self.states
                    .iter()
                    .map(move |i| {
                        let s = states.get(*i).map_or("?", String::as_str);
                        format!("{s}[k-{j}]")
                    })
                    .chain(self.input_names.iter().map(move |u| format!("{u}[k-{j}]")))
                    .collect::<Vec<_>>()
            })
            .collect()
    }
}
