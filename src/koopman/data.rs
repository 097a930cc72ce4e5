//! Training data for EDMD: one-step transitions `(x_0, u, w) → x_1` over named signals,
//! generated from a plant as in the paper (Section 4.2) or read from the transition CSV
//! files of earlier versions (logs with named columns: `log.rs`; designed episodes:
//! `excite.rs`).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::error::{DataError, KoopmanError};
use super::samples::SampleRows;
use crate::plant::{IntegratorOptions, Plant};

/// The paper's number of initial states.
pub const PAPER_SAMPLES: usize = 10_000;
/// The most transitions [`generate`] draws (100 times the paper's). The data and the
/// regression matrices are held in memory (about 1 kB per transition with the paper's
/// dictionary), so a larger request would end in an allocation failure, an abort rather
/// than an error.
pub const MAX_SAMPLES: usize = 1_000_000;
/// The paper's sampling period (s).
pub const PAPER_PERIOD_S: f64 = 60.0;
/// The paper's range of every initial temperature (degC).
pub const PAPER_X_RANGE: (f64, f64) = (10.0, 40.0);
/// The heat pump's running range (kW): 80 % of the rated 26.5 kW up to the rated.
pub const PAPER_U_RANGE: (f64, f64) = (21.2, 26.5);
/// The probability of a stopped heat pump (`u = 0`) in the paper's data.
pub const PAPER_P_OFF: f64 = 0.2;
/// The paper's (constant) ambient temperature (degC).
pub const PAPER_W0: f64 = 10.0;

/// Integrator tolerance (relative and absolute) for generating training data: 1e-7 of a
/// 10..45 degC state is below 5e-6 degC, three orders of magnitude under the one-step output
/// error of the paper's predictor (about 2.5e-3 degC, `stlc fit`'s validation), so the data
/// error cannot show in the fit, and it saves about 30 % of the integration work of the
/// default tolerance (measured: 721 against 1022 right-hand-side evaluations per 60 s step).
pub const DATA_TOLERANCE: f64 = 1e-7;

/// How to draw random transitions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sampling {
    /// Number of transitions.
    pub samples: usize,
    /// Seed of the ChaCha8 generator.
    pub seed: u64,
    /// Every initial state component is uniform in this range.
    pub x_range: (f64, f64),
    /// The running input is uniform in this range.
    pub u_range: (f64, f64),
    /// Probability of `u = 0` instead.
    pub p_off: f64,
    /// The disturbance, constant.
    pub w0: f64,
    /// Length of the transition (s).
    pub period_s: f64,
}

impl Sampling {
    /// The paper's settings with a given number of samples and seed.
    pub fn paper(samples: usize, seed: u64) -> Sampling {
        Sampling {
            samples,
            seed,
            x_range: PAPER_X_RANGE,
            u_range: PAPER_U_RANGE,
            p_off: PAPER_P_OFF,
            w0: PAPER_W0,
            period_s: PAPER_PERIOD_S,
        }
    }

    /// One admissible input: 0 with probability `p_off`, else uniform in `u_range`.
    pub(crate) fn draw_input(&self, rng: &mut ChaCha8Rng) -> f64 {
        if rng.random_bool(self.p_off.clamp(0.0, 1.0)) {
            0.0
        } else {
            uniform(rng, self.u_range)
        }
    }

    /// One initial state with `n` components uniform in `x_range`.
    pub(crate) fn draw_state(&self, rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
        (0..n).map(|_| uniform(rng, self.x_range)).collect()
    }
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// The names of the signals transitions are recorded over, in matrix order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SignalNames {
    /// The states (`x1..x6`).
    pub states: Vec<String>,
    /// The inputs (`u`), one per column of `B`.
    pub inputs: Vec<String>,
    /// The disturbances (`w`), one per column of `E`.
    pub disturbances: Vec<String>,
}

impl SignalNames {
    /// The states, inputs and disturbances of `plant`.
    pub fn of(plant: &Plant) -> SignalNames {
        let names = |v: &[crate::plant::Variable]| v.iter().map(|s| s.name.clone()).collect();
        SignalNames {
            states: names(plant.states()),
            inputs: names(plant.inputs()),
            disturbances: names(plant.disturbances()),
        }
    }
}

/// One-step transitions `(x_0, u, w) → x_1` over named signals, one per entry, grouped into
/// episodes (runs of consecutive samples): entry `k` has `x0[k]`, `u[k]` (one value per
/// input), `w[k]` (one per disturbance) and `x1[k]`.
///
/// The sample rows are owned, or borrowed for `'a` from arrays already in memory
/// ([`SampleRows::borrowed`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Transitions<'a> {
    /// What the columns are.
    pub names: SignalNames,
    /// Initial states.
    pub x0: SampleRows<'a>,
    /// Inputs held over the step, one row per transition.
    pub u: SampleRows<'a>,
    /// Disturbances held over the step, one row per transition.
    pub w: SampleRows<'a>,
    /// States one period later.
    pub x1: SampleRows<'a>,
    /// The episode of each transition (non-decreasing): within an episode `x1[k]` is
    /// `x0[k + 1]`; transitions of independent draws each have their own.
    pub episode: Vec<usize>,
}

impl<'a> Transitions<'a> {
    /// No transitions over `names`.
    pub fn new(names: SignalNames) -> Transitions<'a> {
        Transitions {
            x0: SampleRows::with_width(names.states.len()),
            u: SampleRows::with_width(names.inputs.len()),
            w: SampleRows::with_width(names.disturbances.len()),
            x1: SampleRows::with_width(names.states.len()),
            episode: Vec::new(),
            names,
        }
    }

    /// Transitions over `names` from whole signal groups, row `k` of each the transition `k`,
    /// with the episode of each; [`DataError::DataShape`] unless every group has a row per
    /// transition of one value per named signal, [`DataError::EpisodeOrder`] unless the
    /// episodes are runs in order ([`Transitions::check_shape`]).
    pub fn from_rows(
        names: SignalNames,
        (x0, u, w, x1): (
            SampleRows<'a>,
            SampleRows<'a>,
            SampleRows<'a>,
            SampleRows<'a>,
        ),
        episode: Vec<usize>,
    ) -> Result<Transitions<'a>, KoopmanError> {
        let data = Transitions {
            names,
            x0,
            u,
            w,
            x1,
            episode,
        };
        data.check_shape()?;
        Ok(data)
    }

    /// Appends one transition of episode `episode`: one value per named state (`x0`, `x1`),
    /// input (`u`) and disturbance (`w`), or [`DataError::DataShape`] naming the first list
    /// that does not fit (and nothing is appended).
    pub fn push(
        &mut self,
        x0: impl AsRef<[f64]>,
        u: impl AsRef<[f64]>,
        w: impl AsRef<[f64]>,
        x1: impl AsRef<[f64]>,
        episode: usize,
    ) -> Result<(), KoopmanError> {
        let transition = self.len();
        for (what, rows, row) in [
            ("x0", &self.x0, x0.as_ref()),
            ("u", &self.u, u.as_ref()),
            ("w", &self.w, w.as_ref()),
            ("x1", &self.x1, x1.as_ref()),
        ] {
            if row.len() != rows.width() {
                return Err(DataError::DataShape {
                    what,
                    transition,
                    expected: rows.width(),
                    got: row.len(),
                }
                .into());
            }
        }
        // Each push below is of a row just checked to have its list's width.
        let appended = self.x0.push(x0.as_ref())
            & self.u.push(u.as_ref())
            & self.w.push(w.as_ref())
            & self.x1.push(x1.as_ref());
        debug_assert!(appended);
        self.episode.push(episode);
        Ok(())
    }

    /// Room for `additional` more transitions without reallocating.
    pub fn reserve(&mut self, additional: usize) {
        for rows in [&mut self.x0, &mut self.u, &mut self.w, &mut self.x1] {
            rows.reserve(additional);
        }
        self.episode.reserve(additional);
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.x0.len()
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.x0.is_empty()
    }

    /// Number of distinct episodes.
    pub fn episodes(&self) -> usize {
        let mut ids: Vec<usize> = self.episode.clone();
        ids.dedup();
        ids.len()
    }

    /// The transitions whose episode satisfies `keep`, in order.
    pub fn select(&self, keep: impl Fn(usize) -> bool) -> Transitions<'static> {
        let mut out = Transitions::new(self.names.clone());
        for k in 0..self.len() {
            let (Some(x0), Some(u), Some(w), Some(x1), Some(&e)) = (
                self.x0.get(k),
                self.u.get(k),
                self.w.get(k),
                self.x1.get(k),
                self.episode.get(k),
            ) else {
                break;
            };
            // Rows of `self`'s lists have the widths of `out`'s, which has the same names.
            if keep(e) && out.push(x0, u, w, x1, e).is_err() {
                break;
            }
        }
        out
    }

    /// Checks that every list has one value per named signal in each entry and that the lists
    /// agree in length ([`DataError::DataShape`]), and that episodes are runs in order.
    pub fn check_shape(&self) -> Result<(), KoopmanError> {
        let k = self.len();
        for (what, len) in [
            ("u", self.u.len()),
            ("w", self.w.len()),
            ("x1", self.x1.len()),
            ("episode", self.episode.len()),
        ] {
            if len != k {
                return Err(DataError::DataShape {
                    what,
                    transition: len.min(k),
                    expected: k,
                    got: len,
                }
                .into());
            }
        }
        for (what, rows, expected) in [
            ("x0", &self.x0, self.names.states.len()),
            ("u", &self.u, self.names.inputs.len()),
            ("w", &self.w, self.names.disturbances.len()),
            ("x1", &self.x1, self.names.states.len()),
        ] {
            if rows.width() != expected && !rows.is_empty() {
                return Err(DataError::DataShape {
                    what,
                    transition: 0,
                    expected,
                    got: rows.width(),
                }
                .into());
            }
        }
        // One pass without a branch a transition first (a fit checks its 10^6 transitions
        // every time), each entry against the next as two shifted slices (a loop the
        // compiler vectorises; `windows(2)` compared two options a pair): only data out of
        // order look for where.
        let later = self.episode.get(1..).unwrap_or_default();
        let in_order = self
            .episode
            .iter()
            .zip(later)
            .fold(true, |ordered, (earlier, later)| {
                ordered & (earlier <= later)
            });
        if in_order {
            return Ok(());
        }
        if let Some(k) = (1..k).find(|&i| self.episode.get(i) < self.episode.get(i - 1)) {
            // Episodes are runs of consecutive transitions, in order.
            return Err(DataError::EpisodeOrder {
                transition: k,
                previous: self.episode.get(k - 1).copied().unwrap_or(0),
                episode: self.episode.get(k).copied().unwrap_or(0),
            }
            .into());
        }
        Ok(())
    }
}

/// Draws the paper's data set from `plant` (initial states and inputs drawn sequentially
/// from the seed, so the data do not depend on the thread count; the plant steps run in
/// parallel with rayon).
pub fn generate(plant: &Plant, sampling: &Sampling) -> Result<Transitions<'static>, KoopmanError> {
    if sampling.samples > MAX_SAMPLES {
        return Err(KoopmanError::TooManySamples {
            got: sampling.samples,
            max: MAX_SAMPLES,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(sampling.seed);
    let n = plant.dim();
    let draws: Vec<(Vec<f64>, f64)> = (0..sampling.samples)
        .map(|_| {
            let x = sampling.draw_state(&mut rng, n);
            let u = sampling.draw_input(&mut rng);
            (x, u)
        })
        .collect();
    let opts = IntegratorOptions {
        rtol: DATA_TOLERANCE,
        atol: DATA_TOLERANCE,
        ..IntegratorOptions::default()
    };
    let x1: Vec<Vec<f64>> = draws
        .par_iter()
        .map(|(x, u)| {
            plant
                .step_signals_with(x, &[*u], &[sampling.w0], sampling.period_s, &opts)
                .map(|s| s.x)
        })
        .collect::<Result<_, _>>()?;
    let mut data = Transitions::new(SignalNames::of(plant));
    data.reserve(draws.len());
    for (episode, ((x0, u), x1)) in draws.into_iter().zip(x1).enumerate() {
        data.push(x0, [u], [sampling.w0], x1, episode)?;
    }
    Ok(data)
}

/// The header of the transition CSV files of earlier versions (still read by
/// [`read_csv`] for one input and at most one disturbance): `x1_0..xn_0, u, x1_1..xn_1`, with
/// every input by name in the plant's order where `u` stands; the disturbances' columns,
/// optional, come after it.
pub fn csv_header(plant: &Plant) -> Vec<String> {
    let s0 = plant.states().iter().map(|s| format!("{}_0", s.name));
    let s1 = plant.states().iter().map(|s| format!("{}_1", s.name));
    let inputs = plant.inputs().iter().map(|v| v.name.clone());
    s0.chain(inputs).chain(s1).collect()
}

/// Reads transitions from a CSV file with the header of [`csv_header`] (plus an optional last
/// column named like the disturbance; without it `w = default_w`).
pub fn read_csv(
    path: &std::path::Path,
    plant: &Plant,
    default_w: f64,
) -> Result<Transitions<'static>, KoopmanError> {
    let shown = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| KoopmanError::Io {
        path: shown.clone(),
        source,
    })?;
    read_csv_from(file, &shown, plant, default_w)
}

/// [`read_csv`] from any reader; `origin` names it in errors.
pub fn read_csv_from(
    reader: impl std::io::Read,
    origin: &str,
    plant: &Plant,
    default_w: f64,
) -> Result<Transitions<'static>, KoopmanError> {
    let n = plant.dim();
    // The format has one input column and one optional disturbance column.
    let disturbance = match (plant.inputs(), plant.disturbances()) {
        ([_], []) => None,
        ([_], [d]) => Some(d),
        (inputs, disturbances) => {
            return Err(KoopmanError::TransitionSignals {
                path: origin.to_owned(),
                inputs: inputs.len(),
                disturbances: disturbances.len(),
            });
        }
    };
    let mut expected = csv_header(plant);
    let (mut rdr, header) = open_csv(reader, origin)?;
    let csv_err = |source| KoopmanError::Csv {
        path: origin.to_owned(),
        source,
    };
    let with_w = header.len() == expected.len() + 1;
    if let Some(d) = disturbance.filter(|_| with_w) {
        expected.push(d.name.clone());
    }
    if header != expected {
        return Err(KoopmanError::CsvHeader {
            path: origin.to_owned(),
            expected: format!(
                "{}[,{}]",
                csv_header(plant).join(","),
                disturbance.map_or("w", |d| d.name.as_str())
            ),
            got: header.join(","),
        });
    }
    let mut data = Transitions::new(SignalNames::of(plant));
    for record in rdr.byte_records() {
        let record = record.map_err(csv_err)?;
        let line = record.position().map_or(0, |p| p.line());
        if record.len() != expected.len() {
            return Err(KoopmanError::CsvColumns {
                path: origin.to_owned(),
                line,
                expected: expected.len(),
                got: record.len(),
            });
        }
        let mut values = Vec::with_capacity(record.len());
        for (text, column) in record.iter().zip(&expected) {
            values.push(finite_field(text, origin, line, column)?);
        }
        let w = if with_w {
            values.get(2 * n + 1).copied().unwrap_or(default_w)
        } else {
            default_w
        };
        let episode = data.len();
        let (x0, rest) = values.split_at(n.min(values.len()));
        let (u, x1) = rest.split_at(1.min(rest.len()));
        data.push(x0, u, [w], x1.get(..n).unwrap_or(x1), episode)?;
    }
    Ok(data)
}

/// A CSV reader over `reader` (rows of any length: each reader checks them) and its header,
/// trimmed; `origin` names the file in errors. The data files, logs and centre files are all
/// read through it. Fields are trimmed where they are read ([`finite_field`]): the reader's
/// own trimming copies every record.
pub(crate) fn open_csv<R: std::io::Read>(
    reader: R,
    origin: &str,
) -> Result<(csv::Reader<R>, Vec<String>), KoopmanError> {
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::Headers)
        .from_reader(reader);
    let header = rdr
        .headers()
        .map_err(|source| KoopmanError::Csv {
            path: origin.to_owned(),
            source,
        })?
        .iter()
        .map(str::to_owned)
        .collect();
    Ok((rdr, header))
}

/// The field `field` at `line`, `column` of `origin`, trimmed, as a finite number, or the
/// error that names where it is.
pub(crate) fn finite_field(
    field: &[u8],
    origin: &str,
    line: u64,
    column: &str,
) -> Result<f64, KoopmanError> {
    let text = field.trim_ascii();
    // fast-float2 rounds correctly, as `str::parse` does: the same value, faster.
    let v: f64 = fast_float2::parse(text).map_err(|_| KoopmanError::CsvValue {
        path: origin.to_owned(),
        line,
        column: column.to_owned(),
        text: String::from_utf8_lossy(text).into_owned(),
    })?;
    if !v.is_finite() {
        return Err(KoopmanError::NonFinite {
            path: origin.to_owned(),
            line,
            column: column.to_owned(),
        });
    }
    Ok(v)
}

/// Writes transitions as CSV with the full header of [`csv_header`] (the disturbances'
/// columns included): every input and disturbance of each transition, in the plant's order
/// (the old format, which [`read_csv`] reads back for one input and at most one
/// disturbance; see [`super::log::write_log`] for a log by name).
pub fn write_csv(
    out: &mut dyn std::io::Write,
    plant: &Plant,
    data: &Transitions,
) -> std::io::Result<()> {
    let mut header = csv_header(plant);
    header.extend(plant.disturbances().iter().map(|d| d.name.clone()));
    writeln!(out, "{}", header.join(","))?;
    for (((x0, u), x1), w) in data
        .x0
        .iter()
        .zip(data.u.iter())
        .zip(data.x1.iter())
        .zip(data.w.iter())
    {
        let fields: Vec<String> = x0
            .iter()
            .chain(u)
            .chain(x1)
            .chain(w)
            .map(|v| format!("{v:e}"))
            .collect();
        writeln!(out, "{}", fields.join(","))?;
    }
    Ok(())
}
