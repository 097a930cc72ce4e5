//! Model files: TOML or JSON text → [`LinearModel`] (schema `stlc.model` version 1,
//! `docs/model.md`), with every problem named by file and key (and line and column for
//! syntax errors).

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;

use super::error::{FileSyntaxError, ModelError};
use super::{LinearModel, Matrices, ModelSignals, Quantity, sample_zoh};

/// The schema name of model files.
pub const MODEL_SCHEMA: &str = "stlc.model";
/// The schema version read.
pub const MODEL_VERSION: u32 = 1;

/// Whether the file's matrices are a discrete-time model or a continuous-time one to sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum TimeDomain {
    #[default]
    Discrete,
    Continuous,
}

/// The file form.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    schema: String,
    version: u32,
    #[serde(default)]
    time: TimeDomain,
    period_s: f64,
    // The plant file's spelling (`[[input]]` tables) is read too: one schema for a linear
    // system.
    #[serde(default, alias = "input")]
    inputs: Vec<Quantity>,
    #[serde(alias = "state")]
    states: Vec<Quantity>,
    #[serde(default, alias = "output")]
    outputs: Vec<Quantity>,
    #[serde(default, alias = "disturbance")]
    disturbances: Vec<Quantity>,
    /// The plant file's `[matrices]` table (`A, B, E, C, D` and the offsets `F, G`), instead
    /// of the lower-case top-level keys.
    #[serde(default)]
    matrices: Option<UpperMatrices>,
    #[serde(default)]
    a: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    b: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    e: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    f: Option<Vec<f64>>,
    #[serde(default)]
    c: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    d: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    g: Option<Vec<f64>>,
}

/// The `[matrices]` table of the plant file's spelling.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct UpperMatrices {
    #[serde(rename = "A")]
    a: Vec<Vec<f64>>,
    #[serde(rename = "B", default)]
    b: Option<Vec<Vec<f64>>>,
    #[serde(rename = "E", default)]
    e: Option<Vec<Vec<f64>>>,
    #[serde(rename = "F", default)]
    f: Option<Vec<f64>>,
    #[serde(rename = "C", default)]
    c: Option<Vec<Vec<f64>>>,
    #[serde(rename = "D", default)]
    d: Option<Vec<Vec<f64>>>,
    #[serde(rename = "G", default)]
    g: Option<Vec<f64>>,
}

impl ModelFile {
    /// The file with its matrices in the top-level keys, whichever spelling it used; an
    /// error when it uses both, or gives no `A`.
    fn with_top_level_matrices(mut self, origin: &str) -> Result<ModelFile, ModelError> {
        let Some(m) = self.matrices.take() else {
            if self.a.is_none() {
                return Err(ModelError::MissingStateMatrix {
                    path: origin.to_owned(),
                });
            }
            return Ok(self);
        };
        let top = [
            ("a", self.a.is_some()),
            ("b", self.b.is_some()),
            ("e", self.e.is_some()),
            ("f", self.f.is_some()),
            ("c", self.c.is_some()),
            ("d", self.d.is_some()),
            ("g", self.g.is_some()),
        ];
        if let Some((key, _)) = top.iter().find(|(_, given)| *given) {
            return Err(ModelError::TwoSpellings {
                path: origin.to_owned(),
                key: (*key).to_owned(),
            });
        }
        self.a = Some(m.a);
        self.b = m.b;
        self.e = m.e;
        self.f = m.f;
        self.c = m.c;
        self.d = m.d;
        self.g = m.g;
        Ok(self)
    }
}

/// Reads `path` (JSON for a `.json` extension, else TOML).
pub(super) fn load(path: &Path) -> Result<LinearModel, ModelError> {
    let name = path.display().to_string();
    // A file that cannot be read keeps its stable code (`stlc::model::io`); one that is not
    // text is `stlc::io::not_utf8`.
    let text = crate::diag::read_text(path).map_err(|e| match e {
        crate::diag::TextFileError::Io { source, .. } => ModelError::Io {
            path: name.clone(),
            source,
        },
        other => ModelError::Text(other),
    })?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        from_json(&text, &name)
    } else {
        from_toml(&text, &name)
    }
}

pub(super) fn from_toml(text: &str, origin: &str) -> Result<LinearModel, ModelError> {
    let file: ModelFile = toml::from_str(text).map_err(|e| ModelError::Syntax {
        path: origin.to_owned(),
        error: FileSyntaxError::toml(origin, text, e),
    })?;
    build(origin, file)
}

pub(super) fn from_json(text: &str, origin: &str) -> Result<LinearModel, ModelError> {
    let file: ModelFile = serde_json::from_str(text).map_err(|e| ModelError::Syntax {
        path: origin.to_owned(),
        error: FileSyntaxError::json(origin, text, e),
    })?;
    build(origin, file)
}

fn build(origin: &str, file: ModelFile) -> Result<LinearModel, ModelError> {
    let (time, period_s, signals, matrices) = parts(origin, file)?;
    let matrices = match time {
        TimeDomain::Discrete => matrices,
        TimeDomain::Continuous => sample_zoh(origin, period_s, matrices)?,
    };
    Ok(LinearModel {
        period_s,
        signals,
        m: matrices,
    })
}

/// The signals and matrices of a continuous-time model file as written (not sampled), or
/// `None` for a discrete-time one: what an LTI plant is built from.
pub(crate) fn continuous_parts(
    text: &str,
    origin: &str,
) -> Result<Option<(ModelSignals, Matrices)>, ModelError> {
    let file: ModelFile = toml::from_str(text).map_err(|e| ModelError::Syntax {
        path: origin.to_owned(),
        error: FileSyntaxError::toml(origin, text, e),
    })?;
    let (time, _, signals, matrices) = parts(origin, file)?;
    Ok((time == TimeDomain::Continuous).then_some((signals, matrices)))
}

/// The checked signals and matrices of a file, before any sampling.
fn parts(
    origin: &str,
    file: ModelFile,
) -> Result<(TimeDomain, f64, ModelSignals, Matrices), ModelError> {
    let file = file.with_top_level_matrices(origin)?;
    if file.schema != MODEL_SCHEMA || file.version != MODEL_VERSION {
        return Err(ModelError::Schema {
            path: origin.to_owned(),
            schema: file.schema,
            version: file.version,
        });
    }
    let n = file.states.len();
    let m = file.inputs.len();
    let p = file.disturbances.len();
    // Without outputs the states are the outputs.
    let (outputs, c) = match (file.outputs.is_empty(), file.c) {
        (true, None) => (file.states.clone(), Matrix::Given(DMatrix::identity(n, n))),
        (_, c) => (file.outputs, Matrix::rows(c)),
    };
    let q = outputs.len();
    let mat = |key: &'static str, given: Matrix, rows: usize, cols: usize| {
        given.resolve(origin, key, rows, cols)
    };
    let vec = |key: &'static str, given: Option<Vec<f64>>, len: usize| match given {
        None => Ok::<_, ModelError>(DVector::zeros(len)),
        Some(v) => {
            check_len(origin, key, v.len(), len)?;
            finite(
                origin,
                key,
                v.iter().copied().enumerate().map(|(i, x)| ([i, 0], x)),
                false,
            )?;
            Ok(DVector::from_vec(v))
        }
    };
    let matrices = Matrices {
        a: mat("a", Matrix::rows(file.a), n, n)?,
        b: mat("b", Matrix::rows(file.b), n, m)?,
        e: mat("e", Matrix::rows(file.e), n, p)?,
        f: vec("f", file.f, n)?,
        c: mat("c", c, q, n)?,
        d: mat("d", Matrix::rows(file.d), q, m)?,
        g: vec("g", file.g, q)?,
    };
    let signals = ModelSignals {
        inputs: file.inputs,
        states: file.states,
        outputs,
        disturbances: file.disturbances,
    };
    validate(origin, file.period_s, &signals, &matrices)?;
    Ok((file.time, file.period_s, signals, matrices))
}

/// A matrix as the file gives it.
enum Matrix {
    /// A key of the file (`a` is checked to be present by `with_top_level_matrices`); an
    /// optional key, zero when absent.
    Optional(Option<Vec<Vec<f64>>>),
    /// Computed, not from the file.
    Given(DMatrix<f64>),
}

impl Matrix {
    fn rows(v: Option<Vec<Vec<f64>>>) -> Self {
        Matrix::Optional(v)
    }

    fn resolve(
        self,
        origin: &str,
        key: &'static str,
        rows: usize,
        cols: usize,
    ) -> Result<DMatrix<f64>, ModelError> {
        let given = match self {
            Matrix::Given(m) => return Ok(m),
            Matrix::Optional(None) => return Ok(DMatrix::zeros(rows, cols)),
            Matrix::Optional(Some(v)) => v,
        };
        // A matrix with no columns may be written `[]` or as empty rows.
        if cols == 0 && given.iter().all(Vec::is_empty) {
            return Ok(DMatrix::zeros(rows, 0));
        }
        if given.len() != rows {
            return Err(ModelError::Shape {
                path: origin.to_owned(),
                key: key.to_owned(),
                expected: plural(rows, "row"),
                found: plural(given.len(), "row"),
            });
        }
        for (i, row) in given.iter().enumerate() {
            if row.len() != cols {
                return Err(ModelError::Shape {
                    path: origin.to_owned(),
                    key: format!("{key}[{i}]"),
                    expected: plural(cols, "column"),
                    found: plural(row.len(), "column"),
                });
            }
        }
        finite(
            origin,
            key,
            given
                .iter()
                .enumerate()
                .flat_map(|(i, r)| r.iter().enumerate().map(move |(j, &x)| ([i, j], x))),
            true,
        )?;
        Ok(DMatrix::from_row_iterator(
            rows,
            cols,
            given.into_iter().flatten(),
        ))
    }
}

/// `1 row`, `2 rows`, `1 entry`, `3 entries`.
fn plural(n: usize, noun: &str) -> String {
    match (n, noun.strip_suffix('y')) {
        (1, _) => format!("1 {noun}"),
        (_, Some(stem)) => format!("{n} {stem}ies"),
        (_, None) => format!("{n} {noun}s"),
    }
}

fn check_len(origin: &str, key: &str, found: usize, expected: usize) -> Result<(), ModelError> {
    if found == expected {
        Ok(())
    } else {
        Err(ModelError::Shape {
            path: origin.to_owned(),
            key: key.to_owned(),
            expected: plural(expected, "entry"),
            found: plural(found, "entry"),
        })
    }
}

fn finite(
    origin: &str,
    key: &str,
    values: impl Iterator<Item = ([usize; 2], f64)>,
    matrix: bool,
) -> Result<(), ModelError> {
    for ([i, j], v) in values {
        let key = || {
            if matrix {
                format!("{key}[{i}][{j}]")
            } else {
                format!("{key}[{i}]")
            }
        };
        if !v.is_finite() {
            return Err(ModelError::NonFinite {
                path: origin.to_owned(),
                key: key(),
                value: v,
            });
        }
        if v.abs() > super::MAX_ENTRY_MAGNITUDE {
            return Err(ModelError::EntryTooLarge {
                path: origin.to_owned(),
                key: key(),
                value: v,
                limit: super::MAX_ENTRY_MAGNITUDE,
            });
        }
    }
    Ok(())
}

/// A key, its shape, and the shape the signal lists require.
type ShapeCheck<'a> = (&'a str, (usize, usize), (usize, usize));

/// Checks the shapes of `m` against `signals`, finiteness, the period and unique names.
pub(super) fn validate(
    origin: &str,
    period_s: f64,
    signals: &ModelSignals,
    m: &Matrices,
) -> Result<(), ModelError> {
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(ModelError::Period {
            path: origin.to_owned(),
            period_s,
        });
    }
    let (n, mi, q, p) = (
        signals.states.len(),
        signals.inputs.len(),
        signals.outputs.len(),
        signals.disturbances.len(),
    );
    let shapes: [ShapeCheck<'_>; 7] = [
        ("a", m.a.shape(), (n, n)),
        ("b", m.b.shape(), (n, mi)),
        ("e", m.e.shape(), (n, p)),
        ("f", m.f.shape(), (n, 1)),
        ("c", m.c.shape(), (q, n)),
        ("d", m.d.shape(), (q, mi)),
        ("g", m.g.shape(), (q, 1)),
    ];
    for (key, found, expected) in shapes {
        if found != expected {
            return Err(ModelError::Shape {
                path: origin.to_owned(),
                key: key.to_owned(),
                expected: format!("{}x{}", expected.0, expected.1),
                found: format!("{}x{}", found.0, found.1),
            });
        }
    }
    let all = [
        ("a", &m.a),
        ("b", &m.b),
        ("e", &m.e),
        ("c", &m.c),
        ("d", &m.d),
    ];
    for (key, mat) in all {
        finite(
            origin,
            key,
            (0..mat.nrows())
                .flat_map(|i| (0..mat.ncols()).map(move |j| [i, j]))
                .map(|[i, j]| ([i, j], mat.get((i, j)).copied().unwrap_or(0.0))),
            true,
        )?;
    }
    finite(
        origin,
        "f",
        m.f.iter().copied().enumerate().map(|(i, x)| ([i, 0], x)),
        false,
    )?;
    finite(
        origin,
        "g",
        m.g.iter().copied().enumerate().map(|(i, x)| ([i, 0], x)),
        false,
    )?;
    for (key, list) in [
        ("inputs", &signals.inputs),
        ("states", &signals.states),
        ("outputs", &signals.outputs),
        ("disturbances", &signals.disturbances),
    ] {
        for (i, s) in list.iter().enumerate() {
            if let Some(help) = crate::units::file_unit_problem(&s.unit) {
                return Err(ModelError::UnknownUnit {
                    path: origin.to_owned(),
                    key: format!("{key}[{i}]"),
                    unit: s.unit.clone(),
                    help,
                });
            }
            if list.iter().take(i).any(|t| t.name == s.name) {
                return Err(ModelError::DuplicateName {
                    path: origin.to_owned(),
                    key: format!("{key}[{i}]"),
                    name: s.name.clone(),
                });
            }
        }
    }
    Ok(())
}
