//! Designed training data from a plant file: the declared ranges (or `--range` overrides, or
//! the plant's equilibria) + an [`Excitation`] per input → [`EpisodeDesign`] →
//! [`Transitions`] of whole episodes, seeded.
//!
//! Each episode starts from a state drawn uniformly in the states' ranges, holds one
//! disturbance value drawn uniformly in each disturbance's range, and applies an input
//! sequence of the chosen design over each input's range. Draws are made sequentially from
//! the seed (episode by episode), the plant steps then run in parallel over episodes, so the
//! data do not depend on the thread count.

use nalgebra::DVector;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::data::{DATA_TOLERANCE, MAX_SAMPLES, SignalNames, Transitions};
use super::error::{DataError, KoopmanError, SignalKind};
use crate::plant::{EQUILIBRIUM_MAX_ITER, EQUILIBRIUM_TOL, IntegratorOptions, Plant, Variable};

/// Episodes drawn by default (with [`DEFAULT_EPISODE_LENGTH`], as many transitions as the
/// paper's 10 000).
pub const DEFAULT_EPISODES: usize = 100;
/// Transitions per episode by default.
pub const DEFAULT_EPISODE_LENGTH: usize = 100;
/// Periods a PRBS or steps level is held by default: long enough for the slow modes to
/// respond, short enough for 20 levels per default episode.
pub const DEFAULT_HOLD: usize = 5;
/// The most harmonics of a multisine (fewer for episodes shorter than twice this).
pub const MULTISINE_HARMONICS: usize = 8;
/// The most corners of the input and disturbance box searched for equilibria (2^10): a plant
/// with more inputs and disturbances must declare its state ranges.
pub const MAX_EQUILIBRIUM_CORNERS: usize = 1024;

/// The input signal of an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Excitation {
    /// Independent uniform values every period (white; best one-step conditioning).
    Uniform,
    /// A pseudo-random binary sequence: the range's ends, switching with probability 1/2 at
    /// every hold boundary.
    Prbs,
    /// Piecewise-constant random levels, uniform in the range, held `hold` periods.
    Steps,
    /// A sum of cosines at the first harmonics of the episode length, with random phases,
    /// scaled to stay in the range.
    Multisine,
}

impl std::str::FromStr for Excitation {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "uniform" => Ok(Excitation::Uniform),
            "prbs" => Ok(Excitation::Prbs),
            "steps" => Ok(Excitation::Steps),
            "multisine" => Ok(Excitation::Multisine),
            _ => Err(format!(
                "unknown excitation `{s}` (expected `uniform`, `prbs`, `steps` or `multisine`)"
            )),
        }
    }
}

/// Where a signal's range came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RangeSource {
    /// The plant file's `range`.
    Declared,
    /// A `--range` override (or [`DesignOptions::ranges`]).
    Given,
    /// A constant disturbance ([`DesignOptions::constant_disturbance`]).
    Constant,
    /// The hull of the plant's equilibria over the corners of the input and disturbance
    /// ranges (a state without a declared range).
    Equilibria,
}

/// The range one signal is drawn in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SignalRange {
    /// The signal's name.
    pub name: String,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Its origin.
    pub source: RangeSource,
}

/// A complete, reproducible episode design (recorded in the predictor file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeDesign {
    /// The input signal.
    pub excitation: Excitation,
    /// Number of episodes.
    pub episodes: usize,
    /// Transitions per episode.
    pub length: usize,
    /// Periods a level is held (PRBS, steps).
    pub hold: usize,
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
    /// The period (s).
    pub period_s: f64,
    /// Initial states, per state.
    pub states: Vec<SignalRange>,
    /// Per input.
    pub inputs: Vec<SignalRange>,
    /// Per disturbance (constant over an episode).
    pub disturbances: Vec<SignalRange>,
}

/// What [`EpisodeDesign::for_plant`] needs besides the plant.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignOptions {
    /// The input signal.
    pub excitation: Excitation,
    /// Number of episodes.
    pub episodes: usize,
    /// Transitions per episode.
    pub length: usize,
    /// Periods a level is held.
    pub hold: usize,
    /// The seed.
    pub seed: u64,
    /// The period (s).
    pub period_s: f64,
    /// Ranges that replace (or supply) the plant file's, by signal name.
    pub ranges: Vec<(String, [f64; 2])>,
    /// Every disturbance without an override held at this value.
    pub constant_disturbance: Option<f64>,
}

impl DesignOptions {
    /// The defaults ([`DEFAULT_EPISODES`] of [`DEFAULT_EPISODE_LENGTH`], steps held
    /// [`DEFAULT_HOLD`]) with a given excitation, seed and period.
    pub fn new(excitation: Excitation, seed: u64, period_s: f64) -> DesignOptions {
        DesignOptions {
            excitation,
            episodes: DEFAULT_EPISODES,
            length: DEFAULT_EPISODE_LENGTH,
            hold: DEFAULT_HOLD,
            seed,
            period_s,
            ranges: Vec::new(),
            constant_disturbance: None,
        }
    }
}

fn no_range(kind: SignalKind, name: &str, extra: &str) -> KoopmanError {
    DataError::NoRange {
        kind,
        name: name.to_owned(),
        extra: extra.to_owned(),
    }
    .into()
}

impl EpisodeDesign {
    /// The design for `plant`: each signal's range is the override in `opts.ranges`, else
    /// the declared one; a disturbance may be constant instead; a state without either is
    /// drawn in the hull of the plant's equilibria over the corners of the input and
    /// disturbance ranges. Errors: [`DataError::NoRange`] naming the signal,
    /// [`DataError::UnknownSignal`], [`DataError::EmptyDesign`],
    /// [`KoopmanError::TooManySamples`].
    pub fn for_plant(plant: &Plant, opts: &DesignOptions) -> Result<EpisodeDesign, KoopmanError> {
        for (what, flag, v) in [
            ("episodes", "episodes", opts.episodes),
            ("length", "episode-length", opts.length),
            ("hold", "hold", opts.hold),
        ] {
            if v == 0 {
                return Err(DataError::EmptyDesign { what, flag }.into());
            }
        }
        let total = opts.episodes.saturating_mul(opts.length);
        if total > MAX_SAMPLES {
            return Err(KoopmanError::TooManySamples {
                got: total,
                max: MAX_SAMPLES,
            });
        }
        let all = plant
            .states()
            .iter()
            .chain(plant.inputs())
            .chain(plant.disturbances());
        if let Some((name, _)) = opts
            .ranges
            .iter()
            .find(|(name, _)| !all.clone().any(|v| &v.name == name))
        {
            return Err(DataError::UnknownSignal {
                name: name.clone(),
                known: all
                    .map(|v| format!("`{}`", v.name))
                    .collect::<Vec<_>>()
                    .join(", "),
            }
            .into());
        }
        let given = |v: &Variable| {
            opts.ranges
                .iter()
                .rev()
                .find(|(name, _)| *name == v.name)
                .map(|(_, r)| *r)
        };
        let resolve = |v: &Variable| -> Option<SignalRange> {
            let (range, source) = match (given(v), v.range) {
                (Some(r), _) => (r, RangeSource::Given),
                (None, Some(r)) => (r, RangeSource::Declared),
                (None, None) => return None,
            };
            let [lo, hi] = range;
            Some(SignalRange {
                name: v.name.clone(),
                lo,
                hi,
                source,
            })
        };
        let inputs = plant
            .inputs()
            .iter()
            .map(|v| {
                resolve(v).ok_or_else(|| {
                    no_range(SignalKind::Input, &v.name, "; the excitation spans it")
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let disturbances = plant
            .disturbances()
            .iter()
            .map(|v| match (given(v), opts.constant_disturbance) {
                (None, Some(w)) => Ok(SignalRange {
                    name: v.name.clone(),
                    lo: w,
                    hi: w,
                    source: RangeSource::Constant,
                }),
                _ => resolve(v).ok_or_else(|| {
                    no_range(
                        SignalKind::Disturbance,
                        &v.name,
                        ", or hold every disturbance at one value with `--w0`",
                    )
                }),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut states: Vec<Option<SignalRange>> = plant.states().iter().map(resolve).collect();
        if states.iter().any(Option::is_none) {
            let hull = equilibrium_hull(plant, &inputs, &disturbances, &states);
            for (slot, v) in states.iter_mut().zip(plant.states()) {
                if slot.is_none() {
                    match &hull {
                        Ok(h) => {
                            *slot = h.iter().find(|r| r.name == v.name).cloned();
                        }
                        Err(why) => return Err(no_range(SignalKind::State, &v.name, why)),
                    }
                }
            }
        }
        let states = states
            .into_iter()
            .zip(plant.states())
            .map(|(r, v)| r.ok_or_else(|| no_range(SignalKind::State, &v.name, "")))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(EpisodeDesign {
            excitation: opts.excitation,
            episodes: opts.episodes,
            length: opts.length,
            hold: opts.hold,
            seed: opts.seed,
            period_s: opts.period_s,
            states,
            inputs,
            disturbances,
        })
    }

    /// The input sequence of one episode: `length` vectors of one value per input.
    fn input_sequence(&self, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
        let per_input: Vec<Vec<f64>> = self
            .inputs
            .iter()
            .map(|r| one_signal(self, r, rng))
            .collect();
        (0..self.length)
            .map(|k| {
                // INVARIANT: every sequence has `length` values (`one_signal`).
                per_input
                    .iter()
                    .map(|s| s.get(k).copied().unwrap_or(0.0))
                    .collect()
            })
            .collect()
    }
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// One input's sequence over one episode.
fn one_signal(design: &EpisodeDesign, r: &SignalRange, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let (lo, hi, len, hold) = (r.lo, r.hi, design.length, design.hold);
    match design.excitation {
        Excitation::Uniform => (0..len).map(|_| uniform(rng, lo, hi)).collect(),
        Excitation::Prbs => {
            let mut high = rng.random_bool(0.5);
            (0..len)
                .map(|k| {
                    if k > 0 && k % hold == 0 && rng.random_bool(0.5) {
                        high = !high;
                    }
                    if high { hi } else { lo }
                })
                .collect()
        }
        Excitation::Steps => {
            let mut level = uniform(rng, lo, hi);
            (0..len)
                .map(|k| {
                    if k > 0 && k % hold == 0 {
                        level = uniform(rng, lo, hi);
                    }
                    level
                })
                .collect()
        }
        Excitation::Multisine => {
            let harmonics = MULTISINE_HARMONICS.min(len / 2).max(1);
            let phases: Vec<f64> = (0..harmonics)
                .map(|_| std::f64::consts::TAU * rng.random::<f64>())
                .collect();
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            (0..len)
                .map(|k| {
                    let s: f64 = phases
                        .iter()
                        .enumerate()
                        .map(|(j, phi)| {
                            let f = (j + 1) as f64 / len as f64;
                            (std::f64::consts::TAU * f * k as f64 + phi).cos()
                        })
                        .sum();
                    // |s| <= harmonics, so the value stays in [lo, hi].
                    (mid + half * s / harmonics as f64).clamp(lo, hi)
                })
                .collect()
        }
    }
}

/// One episode's draws: initial state, disturbances, inputs.
struct EpisodeDraw {
    x0: Vec<f64>,
    w: Vec<f64>,
    inputs: Vec<Vec<f64>>,
}

/// Simulates the design on `plant`: `episodes x length` transitions, episode by episode.
pub fn generate_episodes(
    plant: &Plant,
    design: &EpisodeDesign,
) -> Result<Transitions<'static>, KoopmanError> {
    let mut rng = ChaCha8Rng::seed_from_u64(design.seed);
    let draws: Vec<EpisodeDraw> = (0..design.episodes)
        .map(|_| {
            let x0 = design
                .states
                .iter()
                .map(|r| uniform(&mut rng, r.lo, r.hi))
                .collect();
            let w = design
                .disturbances
                .iter()
                .map(|r| uniform(&mut rng, r.lo, r.hi))
                .collect();
            let inputs = design.input_sequence(&mut rng);
            EpisodeDraw { x0, w, inputs }
        })
        .collect();
    let opts = IntegratorOptions {
        rtol: DATA_TOLERANCE,
        atol: DATA_TOLERANCE,
        ..IntegratorOptions::default()
    };
    let runs: Vec<Vec<Vec<f64>>> = draws
        .par_iter()
        .map(|d| {
            let mut states = Vec::with_capacity(d.inputs.len() + 1);
            let mut x = d.x0.clone();
            states.push(x.clone());
            for u in &d.inputs {
                x = plant
                    .step_signals_with(&x, u, &d.w, design.period_s, &opts)?
                    .x;
                states.push(x.clone());
            }
            Ok(states)
        })
        .collect::<Result<_, KoopmanError>>()?;
    let mut data = Transitions::new(SignalNames::of(plant));
    data.reserve(
        runs.iter()
            .map(|states| states.len().saturating_sub(1))
            .sum(),
    );
    for (episode, (d, states)) in draws.into_iter().zip(runs).enumerate() {
        for (u, pair) in d.inputs.into_iter().zip(states.windows(2)) {
            if let [x0, x1] = pair {
                data.push(x0, u, &d.w, x1, episode)?;
            }
        }
    }
    Ok(data)
}

/// `f(x, u, w) = 0` by Newton's method from `guess` (any number of inputs).
pub(crate) fn equilibrium(plant: &Plant, u: &[f64], w: &[f64], guess: &[f64]) -> Option<Vec<f64>> {
    let mut x = guess.to_vec();
    for _ in 0..EQUILIBRIUM_MAX_ITER {
        let f = plant.rhs_signals(&x, u, w).ok()?;
        if f.iter().fold(0.0_f64, |m, v| m.max(v.abs())) < EQUILIBRIUM_TOL {
            return Some(x);
        }
        let jac = plant.jacobian_signals(&x, u, w).ok()?;
        let delta = jac.x.lu().solve(&DVector::from_vec(f))?;
        for (xi, d) in x.iter_mut().zip(delta.iter()) {
            *xi -= d;
        }
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
    }
    None
}

/// The per-state hull of the equilibria at every corner of the input and disturbance
/// ranges: the states the plant can be held at. `Err` says why there is none.
fn equilibrium_hull(
    plant: &Plant,
    inputs: &[SignalRange],
    disturbances: &[SignalRange],
    known: &[Option<SignalRange>],
) -> Result<Vec<SignalRange>, String> {
    let signals: Vec<&SignalRange> = inputs.iter().chain(disturbances).collect();
    let corners = u32::try_from(signals.len())
        .ok()
        .and_then(|k| 1usize.checked_shl(k))
        .filter(|c| *c <= MAX_EQUILIBRIUM_CORNERS)
        .ok_or_else(|| {
            "; with this many inputs and disturbances no default is searched".to_owned()
        })?;
    let guess: Vec<f64> = known
        .iter()
        .map(|r| r.as_ref().map_or(0.0, |r| 0.5 * (r.lo + r.hi)))
        .collect();
    let n = plant.dim();
    let mut lo = vec![f64::INFINITY; n];
    let mut hi = vec![f64::NEG_INFINITY; n];
    for corner in 0..corners {
        let values: Vec<f64> = signals
            .iter()
            .enumerate()
            .map(|(i, r)| if (corner >> i) & 1 == 1 { r.hi } else { r.lo })
            .collect();
        let (u, w) = values.split_at(inputs.len());
        let x = equilibrium(plant, u, w, &guess).ok_or_else(|| {
            "; there is no default either: the plant has no equilibrium at some corner of its input and disturbance ranges"
                .to_owned()
        })?;
        for ((l, h), xi) in lo.iter_mut().zip(hi.iter_mut()).zip(&x) {
            *l = l.min(*xi);
            *h = h.max(*xi);
        }
    }
    Ok(plant
        .states()
        .iter()
        .zip(lo.into_iter().zip(hi))
        .map(|(v, (lo, hi))| SignalRange {
            name: v.name.clone(),
            lo,
            hi,
            source: RangeSource::Equilibria,
        })
        .collect())
}
