//! Dictionaries of observables: monomials in the states, stored as exponent vectors, and
//! optionally radial basis functions after them (`rbf.rs`). Sources: the paper's 16 (eq. 9),
//! all monomials up to a degree, a file (one monomial per line), each optionally `+ tps:K` or
//! `+ gauss:K` → [`Dictionary`] → lifted states `psi(x)`.

use nalgebra::DVector;

use super::delay::{Delays, History};
use super::error::KoopmanError;
use super::rbf::{Rbf, RbfKind};
use super::samples::SampleRows;
use crate::plant::MAX_POWER;
use crate::plant::power;

/// The largest degree `degree:N` accepts (83 observables for 6 states at degree 3; degree 4
/// gives 209 and is as far as a 10 000-sample fit stays well posed).
pub const MAX_DEGREE: u32 = 4;

/// An ordered set of observables over the states: monomials, then radial basis functions.
#[derive(Clone, Debug, PartialEq)]
pub struct Dictionary {
    /// Exponent vectors, one per monomial observable, each of length `n` (the number of
    /// states).
    pub observables: Vec<Vec<u32>>,
    /// Radial basis functions after the monomials (their centres chosen on the training
    /// data by [`Dictionary::placed`]).
    pub rbf: Option<Rbf>,
    /// Delayed states and inputs, last (lifted with [`Dictionary::lift_with_history`]).
    pub delays: Option<Delays>,
}

impl Dictionary {
    /// Validates a list of exponent vectors over `n` states: non-empty, each of length `n`,
    /// powers at most [`MAX_POWER`], no constant, no repeats.
    pub fn new(n: usize, observables: Vec<Vec<u32>>) -> Result<Dictionary, KoopmanError> {
        if observables.is_empty() {
            return Err(KoopmanError::DictionaryInvalid {
                problem: "is empty".to_owned(),
            });
        }
        for (i, e) in observables.iter().enumerate() {
            if e.len() != n {
                return Err(KoopmanError::Shape {
                    path: "<dictionary>".to_owned(),
                    field: "observables".to_owned(),
                    expected: n,
                    got: e.len(),
                });
            }
            if let Some(&p) = e.iter().find(|&&p| p > MAX_POWER) {
                // The same bound as plant terms: beyond it `x^p` overflows for ordinary
                // temperatures and `p` no longer fits `powi`'s `i32`.
                return Err(KoopmanError::DictionaryInvalid {
                    problem: format!(
                        "raises a state to the power {p} in `{}` (at most {MAX_POWER})",
                        format_monomial(e, &default_names(n))
                    ),
                });
            }
            if e.iter().all(|p| *p == 0) {
                // A constant observable is collinear with the constant disturbance row.
                return Err(KoopmanError::DictionaryInvalid {
                    problem: "contains the constant 1 (the disturbance row already plays its part)"
                        .to_owned(),
                });
            }
            if observables.iter().skip(i + 1).any(|o| o == e) {
                return Err(KoopmanError::DictionaryInvalid {
                    problem: format!("lists `{}` twice", format_monomial(e, &default_names(n))),
                });
            }
        }
        Ok(Dictionary {
            observables,
            rbf: None,
            delays: None,
        })
    }

    /// The paper's 16 observables (eq. 9) for the 6-state warm-water plant:
    /// `x1..x6, x3^2, x4^2, x5^2, x3^2 x4, x3 x4^2, x4^2 x5, x4 x5^2, x3^3, x4^3, x5^3`.
    pub fn paper() -> Dictionary {
        let mono = |p: [u32; 6]| p.to_vec();
        let mut observables: Vec<Vec<u32>> = (0..6)
            .map(|i| {
                let mut e = vec![0; 6];
                if let Some(slot) = e.get_mut(i) {
                    *slot = 1;
                }
                e
            })
            .collect();
        observables.extend([
            mono([0, 0, 2, 0, 0, 0]),
            mono([0, 0, 0, 2, 0, 0]),
            mono([0, 0, 0, 0, 2, 0]),
            mono([0, 0, 2, 1, 0, 0]),
            mono([0, 0, 1, 2, 0, 0]),
            mono([0, 0, 0, 2, 1, 0]),
            mono([0, 0, 0, 1, 2, 0]),
            mono([0, 0, 3, 0, 0, 0]),
            mono([0, 0, 0, 3, 0, 0]),
            mono([0, 0, 0, 0, 3, 0]),
        ]);
        Dictionary {
            observables,
            rbf: None,
            delays: None,
        }
    }

    /// Whether this is [`Dictionary::paper`]'s list (whether given as `paper` or as a file
    /// of the same monomials in the same order).
    pub fn is_paper(&self) -> bool {
        *self == Dictionary::paper()
    }

    /// The identity dictionary `x1..xn` (the linearized baseline's observables).
    pub fn identity(n: usize) -> Dictionary {
        Dictionary {
            observables: (0..n)
                .map(|i| (0..n).map(|j| u32::from(i == j)).collect())
                .collect(),
            rbf: None,
            delays: None,
        }
    }

    /// All monomials of total degree 1 to `degree` in `n` states, by degree, then
    /// lexicographically (x1 first).
    pub fn up_to_degree(n: usize, degree: u32) -> Dictionary {
        let mut observables = Vec::new();
        for d in 1..=degree {
            let mut current = vec![0u32; n];
            push_degree(&mut observables, &mut current, 0, d);
        }
        Dictionary {
            observables,
            rbf: None,
            delays: None,
        }
    }

    /// Reads a dictionary file: one monomial per line, factors `name` or `name^k` joined by
    /// `*` or spaces; `#` starts a comment; blank lines are skipped.
    pub fn from_file(
        path: &std::path::Path,
        states: &[String],
    ) -> Result<Dictionary, KoopmanError> {
        let text = crate::diag::read_text(path).map_err(|e| match e {
            crate::diag::TextFileError::Io { source, .. } => KoopmanError::Io {
                path: path.display().to_string(),
                source,
            },
            other => KoopmanError::Text(other),
        })?;
        Dictionary::parse(&text, &path.display().to_string(), states)
    }

    /// Parses dictionary text (see [`Dictionary::from_file`]); `origin` names it in errors.
    pub fn parse(text: &str, origin: &str, states: &[String]) -> Result<Dictionary, KoopmanError> {
        let mut observables = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let bad = || KoopmanError::DictionaryLine {
                path: origin.to_owned(),
                line: i + 1,
                text: line.to_owned(),
                states: states
                    .iter()
                    .map(|s| format!("`{s}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
            };
            let mut e = vec![0u32; states.len()];
            for factor in line.split(|c: char| c == '*' || c.is_whitespace()) {
                if factor.is_empty() {
                    continue;
                }
                let (name, power) = match factor.split_once('^') {
                    Some((name, p)) => (name, p.parse::<u32>().map_err(|_| bad())?),
                    None => (factor, 1),
                };
                let is_name = name.starts_with(|c: char| c.is_alphabetic() || c == '_')
                    && name.chars().all(|c| c.is_alphanumeric() || c == '_');
                let Some(j) = states.iter().position(|s| s == name) else {
                    if !is_name {
                        return Err(bad());
                    }
                    let known = states
                        .iter()
                        .map(|s| format!("`{s}`"))
                        .collect::<Vec<_>>()
                        .join(", ");
                    let closest = crate::text::closest(name, states.iter().map(String::as_str));
                    return Err(KoopmanError::DictionaryState {
                        path: origin.to_owned(),
                        line: i + 1,
                        name: name.to_owned(),
                        help: match closest {
                            Some(c) => format!("did you mean `{c}`? the plant's states: {known}"),
                            None => format!("the plant's states: {known}"),
                        },
                    });
                };
                if power == 0 {
                    return Err(bad());
                }
                if let Some(slot) = e.get_mut(j) {
                    *slot += power;
                }
            }
            observables.push(e);
        }
        Dictionary::new(states.len(), observables)
    }

    /// Resolves a `--dictionary` value: `paper`, `degree:N`, or a file path, optionally
    /// followed by `+tps:K` or `+gauss:K` (K radial basis functions, thin-plate spline or
    /// Gaussian, centres by k-means++ on the training states, seed 0; see
    /// [`Dictionary::placed`]). `tps:K` or `gauss:K` alone keeps the states as the monomials,
    /// so that the measured states are always observables.
    pub fn from_spec(spec: &str, states: &[String]) -> Result<Dictionary, KoopmanError> {
        Dictionary::from_spec_signals(spec, states, &[])
    }

    /// [`Dictionary::from_spec`] that also knows the inputs, for `+delay:D` (the states and
    /// the inputs `D` periods back) or `+delay:D:a,b` (the named ones).
    pub fn from_spec_signals(
        spec: &str,
        states: &[String],
        inputs: &[String],
    ) -> Result<Dictionary, KoopmanError> {
        let bad = || KoopmanError::DictionarySpec {
            spec: spec.to_owned(),
            max_degree: MAX_DEGREE,
        };
        let extra = |p: &str| {
            let p = p.trim();
            p.starts_with("tps:") || p.starts_with("gauss:") || p.starts_with("delay:")
        };
        let parts: Vec<&str> = spec.split('+').collect();
        let (base, tails) = match parts.split_first() {
            Some((first, rest)) if !extra(first) => (Some(first.trim()), rest),
            _ => (None, parts.as_slice()),
        };
        if tails.iter().any(|t| !extra(t)) {
            return Err(bad());
        }
        let mut dictionary = match base {
            Some(base) => Dictionary::monomials_from_spec(base, spec, states)?,
            None => Dictionary::identity(states.len()),
        };
        for tail in tails.iter().map(|t| t.trim()) {
            if let Some(delays) = Delays::parse(tail, states, inputs) {
                if dictionary.delays.is_some() {
                    return Err(bad());
                }
                dictionary.delays = Some(delays.map_err(|_| bad())?);
                continue;
            }
            let (kind, count) = match tail.split_once(':') {
                Some(("tps", k)) => (RbfKind::ThinPlate, k),
                Some(("gauss", k)) => (RbfKind::Gaussian, k),
                _ => return Err(bad()),
            };
            let count: usize = count.trim().parse().map_err(|_| bad())?;
            if !(1..=super::rbf::MAX_RBF).contains(&count) || dictionary.rbf.is_some() {
                return Err(bad());
            }
            dictionary.rbf = Some(Rbf::pending(kind, count, 0));
        }
        Ok(dictionary)
    }

    /// The monomial part of a `--dictionary` value.
    fn monomials_from_spec(
        spec: &str,
        whole: &str,
        states: &[String],
    ) -> Result<Dictionary, KoopmanError> {
        let bad = || KoopmanError::DictionarySpec {
            spec: whole.to_owned(),
            max_degree: MAX_DEGREE,
        };
        if spec == "paper" {
            if states.len() != 6 {
                return Err(KoopmanError::PaperDictionary {
                    states: states.len(),
                });
            }
            return Ok(Dictionary::paper());
        }
        if let Some(d) = spec.strip_prefix("degree:") {
            let degree: u32 = d.trim().parse().map_err(|_| bad())?;
            if !(1..=MAX_DEGREE).contains(&degree) {
                return Err(bad());
            }
            return Ok(Dictionary::up_to_degree(states.len(), degree));
        }
        let path = std::path::Path::new(spec);
        if !path.exists() {
            return Err(bad());
        }
        Dictionary::from_file(path, states)
    }

    /// The dictionary with its radial basis centres chosen on `states` (k-means++, the
    /// functions' seed) if they are not yet; unchanged otherwise.
    pub fn placed(&self, states: &SampleRows) -> Result<Dictionary, KoopmanError> {
        match &self.rbf {
            Some(r) if !r.is_placed() => Ok(Dictionary {
                observables: self.observables.clone(),
                rbf: Some(r.place(states)?),
                delays: self.delays.clone(),
            }),
            _ => Ok(self.clone()),
        }
    }

    /// Where each state is itself an observable (the monomial `x_i`), if every state is.
    /// Lifting multiplies such a monomial out from 1.0 (`1.0 * x_i`), so these lifted values
    /// are the states exactly, bit for bit.
    pub(crate) fn state_observables(&self) -> Option<Vec<usize>> {
        let n = self.observables.first().map_or(0, Vec::len);
        (0..n)
            .map(|i| {
                self.observables
                    .iter()
                    .position(|e| e.iter().enumerate().all(|(j, &p)| p == u32::from(i == j)))
            })
            .collect()
    }

    /// Number of observables (monomials and radial basis functions).
    pub fn len(&self) -> usize {
        self.observables.len()
            + self.rbf.as_ref().map_or(0, |r| r.count)
            + self.delays.as_ref().map_or(0, Delays::len)
    }

    /// True if there are no observables (never for a validated dictionary).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `psi(x)`: the observables at `x` (a dictionary with delays needs the past:
    /// [`Dictionary::lift_with_history`]).
    pub fn lift(&self, x: &[f64]) -> Result<DVector<f64>, KoopmanError> {
        if let Some(d) = &self.delays {
            return Err(super::error::DataError::History {
                need: d.depth,
                got: 0,
            }
            .into());
        }
        self.lift_current(x)
    }

    /// `psi(x, past)`: the observables at `x`, the delayed ones from `past`.
    pub fn lift_with_history(
        &self,
        x: &[f64],
        past: History<'_>,
    ) -> Result<DVector<f64>, KoopmanError> {
        let z = self.lift_current(x)?;
        match &self.delays {
            None => Ok(z),
            Some(d) => {
                let delayed = d.values(past)?;
                Ok(DVector::from_iterator(
                    self.len(),
                    z.iter().copied().chain(delayed),
                ))
            }
        }
    }

    /// The monomials and radial basis functions at `x`.
    fn lift_current(&self, x: &[f64]) -> Result<DVector<f64>, KoopmanError> {
        let n = self.observables.first().map_or(0, Vec::len);
        if x.len() != n {
            return Err(KoopmanError::StateLength {
                expected: n,
                got: x.len(),
            });
        }
        let monomials = self.observables.iter().map(|e| monomial(e, x));
        match &self.rbf {
            None => Ok(DVector::from_iterator(self.observables.len(), monomials)),
            Some(r) if r.is_placed() => Ok(DVector::from_iterator(
                self.observables.len() + r.count,
                monomials.chain(r.values(x)),
            )),
            Some(_) => Err(unplaced()),
        }
    }

    /// Human-readable names (`x3^2*x4`, `tps3`) given the state names.
    pub fn names(&self, states: &[String]) -> Vec<String> {
        self.observables
            .iter()
            .map(|e| format_monomial(e, states))
            .chain(self.rbf.iter().flat_map(Rbf::names))
            .chain(self.delays.iter().flat_map(|d| d.names(states)))
            .collect()
    }
}

/// A dictionary prepared to lift many states (the fit's data) without allocating: its
/// monomials as products of entries of a table of powers, `power(x_j, p)` for each
/// `(state, power)` pair any monomial uses, computed once per state. The entries are the
/// values [`monomial`] multiplies in, multiplied in its order from 1.0, so every lifted value
/// is bit for bit [`Dictionary::lift`]'s; what goes is the per-monomial walk over every
/// exponent, zero or not, with a square-and-multiply loop per factor, which was the largest
/// single cost of a fit's pass over 10^5 transitions (docs/koopman.md, "Large data").
pub(crate) struct PreparedLift<'a> {
    dictionary: &'a Dictionary,
    /// The table's entries: `(state, power)`, each once.
    entries: Vec<(usize, u32)>,
    /// Every monomial's factors as table indices, monomial after monomial.
    factors: Vec<usize>,
    /// Where each monomial's factors end in `factors`.
    ends: Vec<usize>,
}

impl<'a> PreparedLift<'a> {
    /// `dictionary`, prepared.
    pub(crate) fn new(dictionary: &'a Dictionary) -> PreparedLift<'a> {
        let mut entries: Vec<(usize, u32)> = Vec::new();
        let mut factors = Vec::new();
        let mut ends = Vec::with_capacity(dictionary.observables.len());
        for exponents in &dictionary.observables {
            for (j, &p) in exponents.iter().enumerate().filter(|(_, p)| **p > 0) {
                let index = match entries.iter().position(|&e| e == (j, p)) {
                    Some(i) => i,
                    None => {
                        entries.push((j, p));
                        entries.len() - 1
                    }
                };
                factors.push(index);
            }
            ends.push(factors.len());
        }
        PreparedLift {
            dictionary,
            entries,
            factors,
            ends,
        }
    }

    /// The length of the scratch table [`PreparedLift::lift_into`] fills (one per thread).
    pub(crate) fn table_len(&self) -> usize {
        self.entries.len()
    }

    /// Whether [`PreparedLift::lift_columns`] lifts this dictionary: monomials and radial
    /// functions of the current state, no delays.
    pub(crate) fn columnwise(&self) -> bool {
        self.dictionary.delays.is_none()
    }

    /// The observables of `rows` states (`states`: `n` columns of `rows.max(1)` values) column
    /// by column into `out` (`self.len()` columns of as many values): the table of powers for every row, then each monomial as
    /// the product of its table columns from 1.0, the products [`PreparedLift::lift_into`]
    /// forms in the same order, so the same bits, then the radial functions
    /// ([`Rbf::columns_into`]); but a column at a time, in loops the compiler vectorises,
    /// where a row at a time was a dozen products between lookups.
    /// `table` is scratch. Only for [`PreparedLift::columnwise`] dictionaries.
    pub(crate) fn lift_columns(
        &self,
        rows: usize,
        states: &[f64],
        table: &mut Vec<f64>,
        out: &mut [f64],
    ) -> Result<(), KoopmanError> {
        let d = self.dictionary;
        let n = d.observables.first().map_or(0, Vec::len);
        let height = rows.max(1);
        if states.len() != n * height {
            return Err(KoopmanError::StateLength {
                expected: n,
                got: states.len() / height,
            });
        }
        table.resize(self.entries.len() * height, 0.0);
        let monomials = out
            .get_mut(..d.observables.len() * height)
            .unwrap_or_default();
        pulp::Arch::new().dispatch(MonomialColumns {
            lift: self,
            height,
            states,
            powers: table,
            out: monomials,
        });
        match &d.rbf {
            None => {}
            Some(r) if r.is_placed() => {
                let radial = out
                    .get_mut(d.observables.len() * height..)
                    .unwrap_or_default();
                r.columns_into(states, (rows, height), radial);
            }
            Some(_) => return Err(unplaced()),
        }
        Ok(())
    }

    /// `psi(x, past)` into `out` (`self.len()` entries), the past given as the states and
    /// inputs `j + 1` periods ago (`state_ago(j)`, `input_ago(j)`; never called without
    /// delays); `table` is scratch of [`PreparedLift::table_len`] values.
    pub(crate) fn lift_into<'v>(
        &self,
        x: &[f64],
        state_ago: impl Fn(usize) -> Option<&'v [f64]>,
        input_ago: impl Fn(usize) -> Option<&'v [f64]>,
        table: &mut [f64],
        out: &mut [f64],
    ) -> Result<(), KoopmanError> {
        let d = self.dictionary;
        let n = d.observables.first().map_or(0, Vec::len);
        if x.len() != n {
            return Err(KoopmanError::StateLength {
                expected: n,
                got: x.len(),
            });
        }
        debug_assert_eq!(out.len(), d.len(), "lift_into's buffer");
        for (slot, &(j, p)) in table.iter_mut().zip(&self.entries) {
            *slot = x.get(j).map_or(0.0, |&v| power(v, p));
        }
        let undelayed = d.len() - d.delays.as_ref().map_or(0, Delays::len);
        let (current, delayed) = out.split_at_mut(undelayed.min(out.len()));
        let (monomials, radial) = current.split_at_mut(d.observables.len().min(current.len()));
        let mut start = 0;
        for (slot, &end) in monomials.iter_mut().zip(&self.ends) {
            let factors = self.factors.get(start..end).unwrap_or_default();
            *slot = factors
                .iter()
                .fold(1.0, |acc, &i| acc * table.get(i).copied().unwrap_or(0.0));
            start = end;
        }
        match &d.rbf {
            None => {}
            Some(r) if r.is_placed() => {
                for (slot, v) in radial.iter_mut().zip(r.values(x)) {
                    *slot = v;
                }
            }
            Some(_) => return Err(unplaced()),
        }
        match &d.delays {
            None => Ok(()),
            Some(delays) => delays.write(state_ago, input_ago, delayed),
        }
    }
}

fn unplaced() -> KoopmanError {
    KoopmanError::DictionaryInvalid {
        problem: "has radial basis functions without centres (place them on data first)".to_owned(),
    }
}

/// `prod_j x_j^e_j`.
pub(crate) fn monomial(exponents: &[u32], x: &[f64]) -> f64 {
    exponents
        .iter()
        .zip(x)
        .filter(|(p, _)| **p > 0)
        .fold(1.0, |acc, (p, xi)| acc * power(*xi, *p))
}

fn push_degree(out: &mut Vec<Vec<u32>>, current: &mut Vec<u32>, from: usize, remaining: u32) {
    if remaining == 0 {
        out.push(current.clone());
        return;
    }
    for j in from..current.len() {
        if let Some(slot) = current.get_mut(j) {
            *slot += 1;
        }
        push_degree(out, current, j, remaining - 1);
        if let Some(slot) = current.get_mut(j) {
            *slot -= 1;
        }
    }
}

fn default_names(n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("x{i}")).collect()
}

/// `x3^2*x4` from an exponent vector and state names.
pub fn format_monomial(exponents: &[u32], states: &[String]) -> String {
    exponents
        .iter()
        .zip(states)
        .filter(|(p, _)| **p > 0)
        .map(|(p, s)| {
            if *p == 1 {
                s.clone()
            } else {
                format!("{s}^{p}")
            }
        })
        .collect::<Vec<_>>()
        .join("*")
}

/// [`PreparedLift::lift_columns`]'s monomials of a chunk: its table of powers, then each
/// monomial's column, in plain loops over whole columns that the compiler vectorises in the
/// widest vectors the CPU has (pulp's dispatch compiles them for AVX2 as well as for the
/// build's SSE2 baseline: the lifting was a fifth of a 9-monomial fit in SSE2, perf).
struct MonomialColumns<'l, 'v> {
    lift: &'l PreparedLift<'l>,
    /// Values per column.
    height: usize,
    /// The states, column after column.
    states: &'v [f64],
    /// The table: one column per entry.
    powers: &'v mut [f64],
    /// One column per monomial.
    out: &'v mut [f64],
}

impl pulp::WithSimd for MonomialColumns<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let MonomialColumns {
            lift,
            height,
            states,
            powers,
            out,
        } = self;
        for (column, &(j, p)) in powers.chunks_exact_mut(height).zip(&lift.entries) {
            let source = states.get(j * height..(j + 1) * height).unwrap_or_default();
            power_column(source, p, column);
        }
        let powers: &[f64] = powers;
        let factor = |f: usize| powers.get(f * height..(f + 1) * height).unwrap_or_default();
        let mut start = 0;
        for (column, &end) in out.chunks_exact_mut(height).zip(&lift.ends) {
            // [`monomial`]'s product from 1.0, left to right; `1.0 * a` is `a` exactly, so
            // the first factor is taken as it is and the second multiplies it in one loop.
            match lift.factors.get(start..end).unwrap_or_default() {
                [] => column.fill(1.0),
                [a] => column.copy_from_slice(factor(*a)),
                [a, b, rest @ ..] => {
                    for ((acc, x), y) in column.iter_mut().zip(factor(*a)).zip(factor(*b)) {
                        *acc = x * y;
                    }
                    for &f in rest {
                        for (acc, v) in column.iter_mut().zip(factor(f)) {
                            *acc *= v;
                        }
                    }
                }
            }
            start = end;
        }
    }
}

/// `power(v, p)` of every value `v` of `source` into `out`: [`power`]'s square-and-multiply,
/// the same products in the same order (`1.0 * a` is `a`), so the same bits, unrolled for
/// the powers up to 4 into loops the compiler vectorises (a per-value loop over the bits of a
/// run-time exponent does not vectorise).
#[inline(always)]
fn power_column(source: &[f64], p: u32, out: &mut [f64]) {
    let values = out.iter_mut().zip(source);
    match p {
        0 => out.fill(1.0),
        1 => values.for_each(|(o, &x)| *o = x),
        2 => values.for_each(|(o, &x)| *o = x * x),
        3 => values.for_each(|(o, &x)| *o = x * (x * x)),
        4 => values.for_each(|(o, &x)| {
            let square = x * x;
            *o = square * square;
        }),
        _ => values.for_each(|(o, &x)| *o = power(x, p)),
    }
}
