//! Predictor files: a [`Predictor`] ↔ JSON (schema `stlc.predictor` version 1, documented in
//! docs/koopman.md), with one input, disturbance and output written in the single-input form of
//! the paper's files and several in list form.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::delay::Delays;
use super::dictionary::Dictionary;
use super::error::KoopmanError;
use super::predictor::{
    FitInfo, OutputMap, PREDICTOR_SCHEMA, PREDICTOR_VERSION, Predictor, PredictorKind,
    PredictorParts, Quantity, Signature, shape,
};
use super::rbf::Rbf;
use crate::model::FileSyntaxError;

/// The file form: matrices as arrays of rows. A predictor with one input writes `input` and
/// `b_u` (a column), with several `inputs` and `b` (rows); likewise `disturbance`/`b_d`
/// against `disturbances`/`e`, and `output` against `outputs`. The paper's single-input
/// files are therefore unchanged.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PredictorFile {
    schema: String,
    version: u32,
    kind: PredictorKind,
    period_s: f64,
    state_names: Vec<String>,
    state_units: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    input: Option<Quantity>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    inputs: Option<Vec<Quantity>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    disturbance: Option<Quantity>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    disturbances: Option<Vec<Quantity>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    output: Option<OutputMap>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    outputs: Option<Vec<OutputMap>>,
    observable_names: Vec<String>,
    observables: Vec<Vec<u32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rbf: Option<Rbf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    delays: Option<Delays>,
    a: Vec<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    b_u: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    b: Option<Vec<Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    b_d: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    e: Option<Vec<Vec<f64>>>,
    c: Vec<Vec<f64>>,
    offset: Option<Vec<f64>>,
    fit: FitInfo,
}

/// One of a file's two spellings of a list (`input` or `inputs`): exactly one must be given.
fn one_of<T>(
    path: &str,
    single: Option<T>,
    plural: Option<Vec<T>>,
    names: (&'static str, &'static str),
) -> Result<Vec<T>, KoopmanError> {
    match (single, plural) {
        (Some(x), None) => Ok(vec![x]),
        (None, Some(v)) => Ok(v),
        _ => Err(KoopmanError::FileFields {
            path: path.to_owned(),
            single: names.0,
            plural: names.1,
        }),
    }
}

/// A matrix given as one column (`b_u`) or as rows (`b`), `nrows x ncols`.
fn column_or_rows(
    path: &str,
    column: Option<&[f64]>,
    rows: Option<&[Vec<f64>]>,
    names: (&'static str, &'static str),
    nrows: usize,
    ncols: usize,
) -> Result<DMatrix<f64>, KoopmanError> {
    match (column, rows) {
        (Some(c), None) if ncols == 1 => Ok(DMatrix::from_column_slice(
            nrows,
            1,
            vector_of(path, names.0, c, nrows)?.as_slice(),
        )),
        (None, Some(r)) => matrix_of(path, names.1, r, nrows, ncols),
        _ => Err(KoopmanError::FileFields {
            path: path.to_owned(),
            single: names.0,
            plural: names.1,
        }),
    }
}

fn rows_of(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn matrix_of(
    path: &str,
    field: &'static str,
    rows: &[Vec<f64>],
    nrows: usize,
    ncols: usize,
) -> Result<DMatrix<f64>, KoopmanError> {
    if rows.len() != nrows {
        return Err(shape(path, field, nrows, rows.len()));
    }
    if let Some((i, bad)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(shape(path, &format!("{field}[{i}]"), ncols, bad.len()));
    }
    Ok(DMatrix::from_row_iterator(
        nrows,
        ncols,
        rows.iter().flatten().copied(),
    ))
}

fn vector_of(
    path: &str,
    field: &'static str,
    v: &[f64],
    len: usize,
) -> Result<DVector<f64>, KoopmanError> {
    if v.len() != len {
        return Err(shape(path, field, len, v.len()));
    }
    Ok(DVector::from_column_slice(v))
}

impl Predictor {
    /// The predictor as JSON text (pretty-printed, stable field order).
    pub fn to_json(&self) -> Result<String, KoopmanError> {
        let m = self.model().matrices();
        let signals = self.model().signals();
        let state_names = self.state_names();
        let single = |v: &[Quantity]| (v.len() == 1).then(|| v.first().cloned()).flatten();
        let plural = |v: &[Quantity]| (v.len() != 1).then(|| v.to_vec());
        let one_input = signals.inputs.len() == 1;
        let one_disturbance = signals.disturbances.len() == 1;
        let one_output = self.output_maps().len() == 1;
        let file = PredictorFile {
            schema: PREDICTOR_SCHEMA.to_owned(),
            version: PREDICTOR_VERSION,
            kind: self.kind,
            period_s: self.period_s(),
            state_names: state_names.clone(),
            state_units: self
                .lifting()
                .states
                .iter()
                .map(|q| q.unit.clone())
                .collect(),
            input: single(&signals.inputs),
            inputs: plural(&signals.inputs),
            disturbance: single(&signals.disturbances),
            disturbances: plural(&signals.disturbances),
            output: if one_output {
                self.output_maps().first().cloned()
            } else {
                None
            },
            outputs: (!one_output).then(|| self.output_maps().to_vec()),
            observable_names: self.lifting().dictionary.names(&state_names),
            observables: self.lifting().dictionary.observables.clone(),
            rbf: self.lifting().dictionary.rbf.clone(),
            delays: self.lifting().dictionary.delays.clone(),
            a: rows_of(&m.a),
            b_u: one_input.then(|| m.b.column(0).iter().copied().collect()),
            b: (!one_input).then(|| rows_of(&m.b)),
            b_d: one_disturbance.then(|| m.e.column(0).iter().copied().collect()),
            e: (!one_disturbance).then(|| rows_of(&m.e)),
            c: rows_of(&self.c()),
            offset: self.offset().map(|o| o.iter().copied().collect()),
            fit: self.fit.clone(),
        };
        serde_json::to_string_pretty(&file).map_err(|source| KoopmanError::Serialize { source })
    }

    /// Parses predictor JSON; `origin` names it in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Predictor, KoopmanError> {
        let file: PredictorFile = serde_json::from_str(text).map_err(|e| KoopmanError::Json {
            path: origin.to_owned(),
            error: FileSyntaxError::json(origin, text, e),
        })?;
        if file.schema != PREDICTOR_SCHEMA || file.version != PREDICTOR_VERSION {
            return Err(KoopmanError::Schema {
                path: origin.to_owned(),
                schema: file.schema,
                version: file.version,
            });
        }
        let n = file.state_names.len();
        let mut observables = Dictionary::new(n, file.observables)?;
        if let Some(r) = file.rbf {
            r.check(n)?;
            observables.rbf = Some(r);
        }
        if let Some(d) = file.delays {
            d.check(n)?;
            observables.delays = Some(d);
        }
        let big_n = observables.len();
        if file.state_units.len() != n {
            return Err(shape(origin, "state_units", n, file.state_units.len()));
        }
        let inputs = one_of(origin, file.input, file.inputs, ("input", "inputs"))?;
        let disturbances = one_of(
            origin,
            file.disturbance,
            file.disturbances,
            ("disturbance", "disturbances"),
        )?;
        let outputs = one_of(origin, file.output, file.outputs, ("output", "outputs"))?;
        let b = column_or_rows(
            origin,
            file.b_u.as_deref(),
            file.b.as_deref(),
            ("b_u", "b"),
            big_n,
            inputs.len(),
        )?;
        let e = column_or_rows(
            origin,
            file.b_d.as_deref(),
            file.e.as_deref(),
            ("b_d", "e"),
            big_n,
            disturbances.len(),
        )?;
        let states = file
            .state_names
            .into_iter()
            .zip(file.state_units)
            .map(|(name, unit)| Quantity::new(name, unit))
            .collect();
        let parts = PredictorParts {
            kind: file.kind,
            period_s: file.period_s,
            signature: Signature {
                name: file.fit.plant.clone(),
                states,
                inputs,
                disturbances,
                outputs,
            },
            observables,
            a: matrix_of(origin, "a", &file.a, big_n, big_n)?,
            b,
            e,
            c: matrix_of(origin, "c", &file.c, n, big_n)?,
            offset: file
                .offset
                .as_deref()
                .map(|o| vector_of(origin, "offset", o, big_n))
                .transpose()?,
            fit: file.fit,
        };
        Predictor::from_parts(parts, origin)
    }

    /// Reads a predictor file.
    pub fn load(path: &std::path::Path) -> Result<Predictor, KoopmanError> {
        let text = crate::diag::read_text(path).map_err(|e| match e {
            crate::diag::TextFileError::Io { source, .. } => KoopmanError::Io {
                path: path.display().to_string(),
                source,
            },
            other => KoopmanError::Text(other),
        })?;
        Predictor::from_json(&text, &path.display().to_string())
    }

    /// Writes a predictor file.
    pub fn save(&self, path: &std::path::Path) -> Result<(), KoopmanError> {
        let text = self.to_json()?;
        std::fs::write(path, text + "\n").map_err(|source| KoopmanError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}
