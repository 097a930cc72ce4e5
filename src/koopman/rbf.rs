//! Radial-basis observables: a kernel (thin-plate spline or Gaussian) and centres placed by
//! seeded k-means++ on the training states (or read from a predictor file) → the values
//! `phi(|x - c_i|)` a [`super::Dictionary`] appends after its monomials.
//!
//! Distances are measured after dividing each state by its standard deviation in the
//! training data, so that states of different units weigh alike.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use wide::f64x4;

use super::data::{finite_field, open_csv};
use super::error::{DataError, KoopmanError};
use super::samples::SampleRows;

/// Lloyd iterations after the k-means++ seeding: the centres move little after a few
/// (measured on the warm-water data: under 1 % of the width after 10), and 25 bounds the
/// cost at `25 K N` distances.
pub const KMEANS_ITERATIONS: usize = 25;
/// The most radial-basis observables a dictionary may have (each adds a row to the regression
/// and a column to `A`).
pub const MAX_RBF: usize = 500;
/// The most training states k-means places centres on: above it, a seeded sample of this many
/// (in their order). Centres need the shape of the data, not every sample of it: this size
/// is 40 samples per centre at [`MAX_RBF`], and it bounds the placement at
/// `(count + KMEANS_ITERATIONS) * KMEANS_MAX_SAMPLES` distances whatever the data's length.
/// The distance scale is still measured on every state.
pub const KMEANS_MAX_SAMPLES: usize = 20_000;

/// The radial function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RbfKind {
    /// `r^2 ln r` (0 at the centre).
    ThinPlate,
    /// `exp(-(r / width)^2)`.
    Gaussian,
}

/// Radial-basis observables: `count` centres over the `n` states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rbf {
    /// The radial function.
    pub kind: RbfKind,
    /// Number of centres.
    pub count: usize,
    /// Seed of the k-means++ seeding.
    pub seed: u64,
    /// Per state: the unit distances are measured in (the training states' standard
    /// deviation); empty until placed.
    pub scale: Vec<f64>,
    /// The centres, `count` vectors of `n` states; empty until placed.
    pub centers: Vec<Vec<f64>>,
    /// The Gaussian's width (scaled units): the mean distance from a centre to its nearest
    /// other centre; 1 until placed, and for one centre.
    pub width: f64,
}

fn invalid(problem: String) -> KoopmanError {
    KoopmanError::DictionaryInvalid { problem }
}

/// Lanes of the vectorised logarithm ([`ln`]).
const LANES: usize = 4;

/// `ln(x)` by `wide`'s vectorised logarithm (Cephes' rational approximation, within about
/// one ulp of the correctly rounded value), one lane of four: every thin-plate value, the
/// fit's columns of four and a predictor's single state alike, takes its logarithm from the
/// same function, so the fit and the lifting it is used with agree to the bit. glibc's `ln`
/// is a call per value that does not vectorise.
fn ln(x: f64) -> f64 {
    f64x4::splat(x).ln().to_array()[0]
}

/// The thin-plate spline `r^2 ln r = r^2 ln(r^2) / 2` from `r2 = r^2` and `ln(r2)`, and its
/// limit 0 at the centre.
fn thin_plate(r2: f64, ln_r2: f64) -> f64 {
    if r2 > 0.0 { 0.5 * r2 * ln_r2 } else { 0.0 }
}

/// Squared scaled distance.
fn dist2(x: &[f64], c: &[f64], scale: &[f64]) -> f64 {
    x.iter()
        .zip(c)
        .zip(scale)
        .map(|((a, b), s)| {
            let d = (a - b) / s;
            d * d
        })
        .sum()
}

impl Rbf {
    /// `count` functions of `kind` whose centres [`Rbf::place`] will choose.
    pub fn pending(kind: RbfKind, count: usize, seed: u64) -> Rbf {
        Rbf {
            kind,
            count,
            seed,
            scale: Vec::new(),
            centers: Vec::new(),
            width: 1.0,
        }
    }

    /// `kind` functions around the given `centres` (in the states' units; one per function),
    /// whose distance scale and width [`Rbf::place`] measures on the training states.
    pub fn around(kind: RbfKind, centres: Vec<Vec<f64>>) -> Rbf {
        Rbf {
            kind,
            count: centres.len(),
            seed: 0,
            scale: Vec::new(),
            centers: centres,
            width: 1.0,
        }
    }

    /// Whether the centres are chosen and the distance scale measured.
    pub fn is_placed(&self) -> bool {
        self.centers.len() == self.count && self.count > 0 && !self.scale.is_empty()
    }

    /// Whether the centres were given ([`Rbf::around`]) and only the scale and width remain.
    fn has_centres(&self) -> bool {
        self.centers.len() == self.count && self.count > 0
    }

    /// Checks a placed set over `n` states (from a file): sizes, finite values, positive
    /// scales and width.
    pub fn check(&self, n: usize) -> Result<(), KoopmanError> {
        if self.count == 0 || self.count > MAX_RBF {
            return Err(invalid(format!(
                "has {} radial basis functions (1 to {MAX_RBF})",
                self.count
            )));
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if self.centers.len() != self.count
            || self.scale.len() != n
            || self.centers.iter().any(|c| c.len() != n)
        {
            return Err(invalid(format!(
                "has radial basis centres that are not {} vectors of {n} states with {n} scales",
                self.count
            )));
        }
        if !self.scale.iter().all(|s| positive(*s))
            || !positive(self.width)
            || !self.centers.iter().flatten().all(|v| v.is_finite())
        {
            return Err(invalid(
                "has a radial basis scale, width or centre that is not a finite (positive) number"
                    .to_owned(),
            ));
        }
        Ok(())
    }

    /// The centres by k-means++ (seeded) and Lloyd's iterations on `states` (unless given:
    /// [`Rbf::around`]), the distance scale and the width.
    pub fn place(&self, states: &SampleRows) -> Result<Rbf, KoopmanError> {
        let n = states.width();
        if self.count == 0 || self.count > MAX_RBF || states.len() < self.count {
            return Err(invalid(format!(
                "asks for {} radial basis centres from {} states (1 to {MAX_RBF}, at most one per sample)",
                self.count,
                states.len()
            )));
        }
        let k = states.len() as f64;
        let scale: Vec<f64> = (0..n)
            .map(|j| {
                let col = || states.iter().filter_map(|x| x.get(j));
                let mean = col().sum::<f64>() / k;
                let var = col().map(|v| (v - mean) * (v - mean)).sum::<f64>() / k;
                // A state constant in the data: any scale measures it the same.
                if var > 0.0 { var.sqrt() } else { 1.0 }
            })
            .collect();
        if self.has_centres() && self.centers.iter().any(|c| c.len() != n) {
            return Err(invalid(format!(
                "has radial basis centres that are not vectors of the {n} fitted states"
            )));
        }
        let centers = if self.has_centres() {
            self.centers.clone()
        } else {
            self.k_means(&states.iter().collect::<Vec<_>>(), &scale)
        };
        let width = if centers.len() > 1 {
            let nearest_other: Vec<f64> = centers
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    centers
                        .iter()
                        .enumerate()
                        .filter(|(j, _)| *j != i)
                        .map(|(_, o)| dist2(c, o, &scale).sqrt())
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
            let mean = nearest_other.iter().sum::<f64>() / nearest_other.len() as f64;
            if mean.is_finite() && mean > 0.0 {
                mean
            } else {
                1.0
            }
        } else {
            1.0
        };
        Ok(Rbf {
            kind: self.kind,
            count: self.count,
            seed: self.seed,
            scale,
            centers,
            width,
        })
    }

    /// `count` centres by k-means++ (seeded) and Lloyd's iterations on `states` (a seeded
    /// sample of [`KMEANS_MAX_SAMPLES`] of them above that many), distances in `scale`.
    fn k_means(&self, states: &[&[f64]], scale: &[f64]) -> Vec<Vec<f64>> {
        let n = states.first().map_or(0, |x| x.len());
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let thinned: Vec<&[f64]>;
        let states = if states.len() > KMEANS_MAX_SAMPLES {
            let mut picked =
                rand::seq::index::sample(&mut rng, states.len(), KMEANS_MAX_SAMPLES).into_vec();
            picked.sort_unstable();
            thinned = picked
                .into_iter()
                .filter_map(|i| states.get(i).copied())
                .collect();
            &thinned
        } else {
            states
        };
        let pick = |rng: &mut ChaCha8Rng| rng.random_range(0..states.len());
        let mut centers: Vec<Vec<f64>> = Vec::with_capacity(self.count);
        centers.extend(states.get(pick(&mut rng)).map(|c| c.to_vec()));
        let mut nearest: Vec<f64> = states
            .iter()
            .map(|x| centers.first().map_or(0.0, |c| dist2(x, c, scale)))
            .collect();
        while centers.len() < self.count {
            let total: f64 = nearest.iter().sum();
            let next = if total > 0.0 {
                let mut target = total * rng.random::<f64>();
                nearest
                    .iter()
                    .position(|d| {
                        target -= d;
                        target <= 0.0
                    })
                    .unwrap_or(states.len() - 1)
            } else {
                pick(&mut rng)
            };
            let Some(c) = states.get(next) else { break };
            // Each sample's distance on its own (rayon): the same numbers on any thread count.
            nearest
                .par_iter_mut()
                .zip(states.par_iter())
                .for_each(|(d, x)| *d = d.min(dist2(x, c, scale)));
            centers.push(c.to_vec());
        }
        let mut previous: Vec<usize> = Vec::new();
        for _ in 0..KMEANS_ITERATIONS {
            let mut sums = vec![vec![0.0; n]; centers.len()];
            let mut counts = vec![0usize; centers.len()];
            // The nearest centre of each sample in parallel (the costly part, K distances a
            // sample); the sums in sample order, so the centres do not depend on the threads.
            let assigned: Vec<usize> = states
                .par_iter()
                .map(|x| {
                    centers
                        .iter()
                        .enumerate()
                        .map(|(i, c)| (i, dist2(x, c, scale)))
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map_or(0, |(i, _)| i)
                })
                .collect();
            // The same assignment gives the same sums, hence the same centres, bit for bit:
            // the remaining iterations would change nothing.
            if assigned == previous {
                break;
            }
            for (x, &best) in states.iter().zip(&assigned) {
                if let (Some(s), Some(c)) = (sums.get_mut(best), counts.get_mut(best)) {
                    for (sj, xj) in s.iter_mut().zip(x.iter()) {
                        *sj += xj;
                    }
                    *c += 1;
                }
            }
            for ((c, s), m) in centers.iter_mut().zip(sums).zip(counts) {
                // An empty cluster keeps its centre.
                if m > 0 {
                    *c = s.into_iter().map(|v| v / m as f64).collect();
                }
            }
            previous = assigned;
        }
        centers
    }

    /// The value of every function at `x`, in centre order.
    pub fn values<'a>(&'a self, x: &'a [f64]) -> impl Iterator<Item = f64> + 'a {
        self.centers.iter().map(move |c| {
            let r2 = dist2(x, c, &self.scale);
            match self.kind {
                RbfKind::ThinPlate => thin_plate(r2, ln(r2)),
                RbfKind::Gaussian => self.gaussian(r2),
            }
        })
    }

    /// [`Rbf::values`] of `rows` states at once, column by column: `states` holds the `n`
    /// states as columns of `height` values, and `out` gets one column of `height` per centre
    /// (its first `rows` values written); the centres must be placed. The same operations in the same order as
    /// [`Rbf::values`], so the same bits, in loops that vectorise: at 10^5 transitions of 48
    /// thin-plate functions the logarithm a value was most of a fit's lifting.
    pub(crate) fn columns_into(
        &self,
        states: &[f64],
        (rows, height): (usize, usize),
        out: &mut [f64],
    ) {
        for (column, c) in out.chunks_exact_mut(height.max(1)).zip(&self.centers) {
            let column = column.get_mut(..rows).unwrap_or_default();
            // `dist2`'s sum, a state at a time over the whole column.
            column.fill(0.0);
            for ((x, &cj), &sj) in states.chunks_exact(height.max(1)).zip(c).zip(&self.scale) {
                for (r2, &a) in column.iter_mut().zip(x) {
                    let d = (a - cj) / sj;
                    *r2 += d * d;
                }
            }
            match self.kind {
                RbfKind::ThinPlate => {
                    let mut lanes = column.chunks_exact_mut(LANES);
                    for r2 in &mut lanes {
                        let ln = f64x4::from(&*r2).ln().to_array();
                        for (v, l) in r2.iter_mut().zip(ln) {
                            *v = thin_plate(*v, l);
                        }
                    }
                    for v in lanes.into_remainder() {
                        *v = thin_plate(*v, ln(*v));
                    }
                }
                RbfKind::Gaussian => {
                    for v in column.iter_mut() {
                        *v = self.gaussian(*v);
                    }
                }
            }
        }
    }

    fn gaussian(&self, r2: f64) -> f64 {
        (-r2 / (self.width * self.width)).exp()
    }

    /// Names of the observables (`tps1`, `gauss3`).
    pub fn names(&self) -> impl Iterator<Item = String> + '_ {
        let prefix = match self.kind {
            RbfKind::ThinPlate => "tps",
            RbfKind::Gaussian => "gauss",
        };
        (1..=self.count).map(move |i| format!("{prefix}{i}"))
    }
}

/// Reads radial basis centres (`stlc fit --centres`): CSV with a header naming each of
/// `states` once, in any order, and one row per centre in the states' units. The centres
/// come back in the states' order.
pub fn read_centres(
    path: &std::path::Path,
    states: &[String],
) -> Result<Vec<Vec<f64>>, KoopmanError> {
    let shown = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| KoopmanError::Io {
        path: shown.clone(),
        source,
    })?;
    read_centres_from(file, &shown, states)
}

/// [`read_centres`] from any reader; `origin` names it in errors.
pub fn read_centres_from(
    reader: impl std::io::Read,
    origin: &str,
    states: &[String],
) -> Result<Vec<Vec<f64>>, KoopmanError> {
    let (mut rdr, header) = open_csv(reader, origin)?;
    let csv_err = |source| KoopmanError::Csv {
        path: origin.to_owned(),
        source,
    };
    // Column of each state; the header must be a permutation of the states.
    let columns: Option<Vec<usize>> = states
        .iter()
        .map(|s| header.iter().position(|h| h == s))
        .collect();
    let columns = match columns {
        Some(c) if header.len() == states.len() => c,
        _ => {
            return Err(DataError::CentresHeader {
                path: origin.to_owned(),
                expected: states
                    .iter()
                    .map(|s| format!("`{s}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                got: header.join(","),
            }
            .into());
        }
    };
    let mut centres = Vec::new();
    for record in rdr.records() {
        let record = record.map_err(csv_err)?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != header.len() {
            return Err(KoopmanError::CsvColumns {
                path: origin.to_owned(),
                line,
                expected: header.len(),
                got: record.len(),
            });
        }
        let centre = columns
            .iter()
            .zip(states)
            .map(|(&column, state)| {
                finite_field(
                    record.get(column).unwrap_or_default().as_bytes(),
                    origin,
                    line,
                    state,
                )
            })
            .collect::<Result<Vec<f64>, KoopmanError>>()?;
        centres.push(centre);
    }
    Ok(centres)
}
