//! LTI plant files (`form = "lti"`): the matrices of `dx/dt = A x + B u + E w`,
//! `y = C x + D u` → a [`Plant`] whose polynomial terms are the nonzero matrix entries (each a
//! degree-one monomial), so that an LTI plant is integrated, linearised and fitted by the same
//! code as any other plant.

use miette::NamedSource;
use serde::Deserialize;
use toml::Spanned;

use super::error::PlantError;
use super::file::{FileOutput, FileVariable};
use super::model::{Output, Plant, Term, Variable};

/// A matrix as written: rows of numbers, each row with its span for diagnostics.
type FileMatrix = Spanned<Vec<Spanned<Vec<f64>>>>;

/// The `[matrices]` table of an LTI plant file (units: state units per second per unit of
/// the column's quantity for `A`, `B`, `E`; output units per unit for `C`, `D`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FileMatrices {
    /// `n x n`, 1/s.
    #[serde(rename = "A")]
    a: FileMatrix,
    /// `n x m`.
    #[serde(rename = "B")]
    b: FileMatrix,
    /// `n x p`; zero when absent.
    #[serde(rename = "E", default)]
    e: Option<FileMatrix>,
    /// `q x n`.
    #[serde(rename = "C")]
    c: FileMatrix,
    /// `q x m`; zero (no feedthrough) when absent.
    #[serde(rename = "D", default)]
    d: Option<FileMatrix>,
}

/// The signal declarations of an LTI plant file.
pub(super) struct Declared {
    pub(super) name: String,
    pub(super) description: String,
    pub(super) states: Vec<FileVariable>,
    pub(super) inputs: Vec<FileVariable>,
    pub(super) disturbances: Vec<FileVariable>,
    pub(super) outputs: Vec<FileOutput>,
}

/// Checks that `matrix` (the value of `matrices.{key}`) is `rows x cols` with finite
/// entries and returns its rows.
fn checked(
    key: &'static str,
    matrix: FileMatrix,
    rows: usize,
    cols: usize,
    source: &dyn Fn() -> NamedSource<String>,
) -> Result<Vec<Vec<f64>>, PlantError> {
    let span = matrix.span();
    let given = matrix.into_inner();
    if given.len() != rows {
        return Err(PlantError::MatrixRows {
            key,
            expected: rows,
            got: given.len(),
            src: source(),
            at: span.into(),
        });
    }
    let mut out = Vec::with_capacity(rows);
    for (i, row) in given.into_iter().enumerate() {
        let at = row.span().into();
        let row = row.into_inner();
        if row.len() != cols {
            let small = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
            return Err(PlantError::MatrixColumns {
                key,
                row: small(i + 1),
                expected: small(cols),
                got: small(row.len()),
                src: source(),
                at,
            });
        }
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(PlantError::NonFiniteEntry {
                key,
                row: i + 1,
                column: j + 1,
                src: source(),
                at,
            });
        }
        out.push(row);
    }
    Ok(out)
}

/// Builds the plant of an LTI file from its declarations and matrices.
pub(super) fn build(
    declared: Declared,
    matrices: Spanned<FileMatrices>,
    source: &dyn Fn() -> NamedSource<String>,
) -> Result<Plant, PlantError> {
    let states: Vec<Variable> = declared.states.into_iter().map(Variable::from).collect();
    let inputs: Vec<Variable> = declared.inputs.into_iter().map(Variable::from).collect();
    let disturbances: Vec<Variable> = declared
        .disturbances
        .into_iter()
        .map(Variable::from)
        .collect();
    super::file::variable_names(&states, &inputs, &disturbances)?;
    let (n, m, p, q) = (
        states.len(),
        inputs.len(),
        disturbances.len(),
        declared.outputs.len(),
    );
    if n == 0 {
        return Err(PlantError::NoStates);
    }
    let matrices = matrices.into_inner();
    let a = checked("A", matrices.a, n, n, source)?;
    let b = checked("B", matrices.b, n, m, source)?;
    let e = match matrices.e {
        Some(e) => checked("E", e, n, p, source)?,
        None => vec![vec![0.0; p]; n],
    };
    let c = checked("C", matrices.c, q, n, source)?;
    let d = match matrices.d {
        Some(d) => checked("D", d, q, m, source)?,
        None => vec![Vec::new(); q],
    };
    for out in &declared.outputs {
        if let Some(weights) = &out.coefficients {
            return Err(PlantError::FormMismatch {
                key: "output.coefficients",
                form: "lti",
                src: source(),
                at: weights.span().into(),
            });
        }
    }

    let outputs = declared
        .outputs
        .into_iter()
        .zip(c.into_iter().zip(d))
        .map(|(out, (coefficients, feedthrough))| Output {
            variable: Variable {
                name: out.name,
                unit: out.unit,
                description: out.description,
                range: None,
            },
            coefficients,
            feedthrough,
        })
        .collect();
    assemble(
        (declared.name, declared.description),
        [states, inputs, disturbances],
        outputs,
        [&a, &b, &e],
    )
}

/// The plant of `dx/dt = A x + B u + E w` with the given outputs: one degree-one term per
/// nonzero entry of `A`, `B`, `E` (rows of the three, in that order).
pub(super) fn assemble(
    (name, description): (String, String),
    [states, inputs, disturbances]: [Vec<Variable>; 3],
    outputs: Vec<Output>,
    [a, b, e]: [&[Vec<f64>]; 3],
) -> Result<Plant, PlantError> {
    let (n, m) = (states.len(), inputs.len());
    let vars = n + m + disturbances.len();
    let mut terms = Vec::new();
    for (i, (a_row, (b_row, e_row))) in a.iter().zip(b.iter().zip(e)).enumerate() {
        let columns = a_row
            .iter()
            .map(|v| ("A", *v))
            .chain(b_row.iter().map(|v| ("B", *v)))
            .chain(e_row.iter().map(|v| ("E", *v)));
        for (j, (key, coefficient)) in columns.enumerate() {
            // Exact zeros are structural (no coupling), not small coefficients.
            if coefficient == 0.0 {
                continue;
            }
            let mut exponents = vec![0u32; vars];
            if let Some(slot) = exponents.get_mut(j) {
                *slot = 1;
            }
            let column = match key {
                "A" => j,
                "B" => j - n,
                _ => j - n - m,
            };
            terms.push(Term {
                row: i,
                coefficient,
                exponents,
                label: Some(format!("{key}[{},{}]", i + 1, column + 1)),
            });
        }
    }
    Plant::with_signals(
        name,
        description,
        states,
        inputs,
        disturbances,
        outputs,
        terms,
    )
}
