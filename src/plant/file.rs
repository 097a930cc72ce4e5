//! Plant files (TOML, schema `stlc.plant` version 1, documented in docs/plant.md) and the
//! built-in presets: text → [`Plant`].
//!
//! Three forms share the schema: `form = "polynomial"` (the default: `[[equation]]` tables of
//! polynomial terms), `form = "lti"` (matrices `A, B, E, C, D`, read by `lti.rs` into the
//! same polynomial terms) and `form = "expr"` (right-hand sides written as expressions, read
//! by `expr/file.rs`). `[input]`, `[disturbance]` and `[output]` may be written once as a
//! table or repeated as `[[input]]` arrays of tables for several signals.

use std::collections::BTreeMap;
use std::path::Path;

use miette::{NamedSource, SourceSpan};
use serde::Deserialize;
use toml::Spanned;

use super::error::PlantError;
use super::model::{Output, Plant, Term, Variable};

/// The schema name a plant file must declare.
pub const SCHEMA: &str = "stlc.plant";
/// The schema version this build reads.
pub const SCHEMA_VERSION: u32 = 1;

/// The built-in presets: name and file text (embedded at compile time).
pub const PRESETS: &[(&str, &str)] = &[
    (
        "reconstructed",
        include_str!("../../plants/reconstructed.toml"),
    ),
    ("table-a", include_str!("../../plants/table-a.toml")),
    ("calibrated", include_str!("../../plants/calibrated.toml")),
];

/// The preset used when no `--plant` is given.
pub const DEFAULT_PRESET: &str = "reconstructed";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FileVariable {
    name: String,
    unit: String,
    #[serde(default)]
    description: String,
    /// `[lo, hi]`: the values the quantity can physically take (see [`Variable::range`]).
    #[serde(default)]
    range: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FileOutput {
    pub(super) name: String,
    pub(super) unit: String,
    #[serde(default)]
    pub(super) description: String,
    /// State name → weight (polynomial form; an LTI plant gives `C` instead).
    #[serde(default)]
    pub(super) coefficients: Option<Spanned<BTreeMap<String, f64>>>,
    /// Input name → feedthrough weight (polynomial form; an LTI plant gives `D`).
    #[serde(default)]
    pub(super) feedthrough: Option<BTreeMap<String, f64>>,
}

/// A signal declared once (`[input]`) or several times (`[[input]]`): one deserializer for
/// both, so that serde's messages (unknown or missing field) stay those of the table.
#[derive(Debug)]
pub(super) struct OneOrMany<T>(pub(super) Vec<T>);

impl<T> Default for OneOrMany<T> {
    fn default() -> Self {
        OneOrMany(Vec::new())
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for OneOrMany<T> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> serde::de::Visitor<'de> for Visitor<T> {
            type Value = OneOrMany<T>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a table or an array of tables")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<Self::Value, A::Error> {
                T::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(|one| OneOrMany(vec![one]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                seq: A,
            ) -> Result<Self::Value, A::Error> {
                Vec::<T>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq))
                    .map(OneOrMany)
            }
        }
        deserializer.deserialize_any(Visitor(std::marker::PhantomData))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileTime {
    unit: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileTerm {
    #[serde(default)]
    label: Option<String>,
    coefficient: f64,
    /// Variable name → power; empty for a constant term.
    #[serde(default)]
    powers: BTreeMap<String, u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileEquation {
    state: String,
    terms: Vec<FileTerm>,
}

/// The three forms of a plant file.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum Form {
    /// `[[equation]]` tables of polynomial terms.
    #[default]
    Polynomial,
    /// `[matrices]` `A, B, E, C, D` of `dx/dt = A x + B u + E w`, `y = C x + D u`.
    Lti,
    /// `[[equation]]` tables with `der = "..."` expressions (`expr/file.rs`).
    Expr,
}

/// The form alone, read first: an expression plant has its own schema (`expr/file.rs`).
#[derive(Debug, Deserialize)]
struct FormProbe {
    #[serde(default)]
    form: Form,
    #[serde(default)]
    schema: Option<String>,
}

/// A continuous-time model file as the LTI plant `dx/dt = A x + B u + E w`, `y = C x + D u`
/// (one schema for a linear system). A discrete-time model, or one with the offsets `f`,
/// `g`, has no such plant: [`PlantError::ModelFile`] says how to run it instead.
fn model_plant(text: &str, origin: &str) -> Result<Plant, PlantError> {
    let refused = || PlantError::ModelFile {
        path: origin.to_owned(),
    };
    let parts = crate::model::continuous_parts(text, origin)
        .map_err(|source| PlantError::InvalidModelFile { source })?;
    let Some((signals, m)) = parts else {
        return Err(refused());
    };
    if m.f.iter().chain(m.g.iter()).any(|v| *v != 0.0) {
        return Err(refused());
    }
    let rows = |mat: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        mat.row_iter()
            .map(|r| r.iter().copied().collect())
            .collect()
    };
    let variables = |qs: &[crate::model::Quantity]| -> Vec<Variable> {
        qs.iter()
            .map(|q| Variable {
                name: q.name.clone(),
                unit: q.unit.clone(),
                description: String::new(),
                range: None,
            })
            .collect()
    };
    let outputs = variables(&signals.outputs)
        .into_iter()
        .zip(rows(&m.c).into_iter().zip(rows(&m.d)))
        .map(|(variable, (coefficients, feedthrough))| Output {
            variable,
            coefficients,
            feedthrough,
        })
        .collect();
    let name = Path::new(origin)
        .file_stem()
        .map_or_else(|| origin.to_owned(), |s| s.to_string_lossy().into_owned());
    super::lti::assemble(
        (name, format!("the continuous-time model `{origin}`")),
        [
            variables(&signals.states),
            variables(&signals.inputs),
            variables(&signals.disturbances),
        ],
        outputs,
        [&rows(&m.a), &rows(&m.b), &rows(&m.e)],
    )
}

/// Checks the schema, its version and the time unit of a plant file.
pub(super) fn check_header(
    schema: &str,
    version: u32,
    time_unit: &str,
    source: &dyn Fn() -> NamedSource<String>,
) -> Result<(), PlantError> {
    if schema != SCHEMA || version != SCHEMA_VERSION {
        return Err(PlantError::Schema {
            schema: schema.to_owned(),
            version,
        });
    }
    if time_unit != "s" {
        return Err(PlantError::Syntax {
            message: format!("time unit `{time_unit}` is not supported, use `s`"),
            src: source(),
            at: None,
        });
    }
    Ok(())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlantFile {
    name: String,
    #[serde(default)]
    description: String,
    schema: String,
    version: u32,
    #[serde(default)]
    form: Form,
    time: FileTime,
    state: Vec<FileVariable>,
    input: OneOrMany<FileVariable>,
    /// None for a plant that no outside signal drives.
    #[serde(default)]
    disturbance: OneOrMany<FileVariable>,
    output: OneOrMany<FileOutput>,
    #[serde(default)]
    equation: Option<Spanned<Vec<FileEquation>>>,
    #[serde(default)]
    matrices: Option<Spanned<super::lti::FileMatrices>>,
}

impl From<FileVariable> for Variable {
    fn from(v: FileVariable) -> Self {
        Variable {
            name: v.name,
            unit: v.unit,
            description: v.description,
            range: v.range,
        }
    }
}

impl Plant {
    /// A built-in preset by name (`reconstructed`, `table-a`, `calibrated`).
    pub fn preset(name: &str) -> Result<Plant, PlantError> {
        let (_, text) = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| unknown_preset(name))?;
        Plant::from_toml_str(text, &format!("<preset {name}>"))
    }

    /// The names of the built-in presets.
    pub fn preset_names() -> impl Iterator<Item = &'static str> {
        PRESETS.iter().map(|(n, _)| *n)
    }

    /// A preset name or the path of a plant file: presets win. A bare word that is neither a
    /// preset nor an existing file is an unknown preset; anything that looks like a path (a
    /// directory part or an extension) is read as a file, so a missing file is an I/O error.
    pub fn load(name_or_path: &str) -> Result<Plant, PlantError> {
        if PRESETS.iter().any(|(n, _)| *n == name_or_path) {
            return Plant::preset(name_or_path);
        }
        let path = Path::new(name_or_path);
        let looks_like_path = path.components().count() > 1 || path.extension().is_some();
        if !looks_like_path && !path.exists() {
            return Err(unknown_preset(name_or_path));
        }
        Plant::from_file(path)
    }

    /// Reads a plant file.
    pub fn from_file(path: &Path) -> Result<Plant, PlantError> {
        if path.is_dir() {
            return Err(PlantError::Io {
                path: path.display().to_string(),
                source: std::io::Error::from(std::io::ErrorKind::IsADirectory),
            });
        }
        let text = crate::diag::read_text(path).map_err(|e| match e {
            crate::diag::TextFileError::Io { source, .. } => PlantError::Io {
                path: path.display().to_string(),
                source,
            },
            other => PlantError::Text(other),
        })?;
        Plant::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses plant-file text; `origin` names it in diagnostics.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Plant, PlantError> {
        let source = || NamedSource::new(origin, text.to_owned());
        let syntax = |e: toml::de::Error| PlantError::Syntax {
            message: e.message().to_owned(),
            src: source(),
            at: e.span().map(SourceSpan::from),
        };
        let probe: FormProbe = toml::from_str(text).map_err(&syntax)?;
        if probe.schema.as_deref() == Some(crate::model::MODEL_SCHEMA) {
            return model_plant(text, origin);
        }
        if probe.form == Form::Expr {
            return super::expr::from_file(text, origin);
        }
        let file: PlantFile = toml::from_str(text).map_err(&syntax)?;
        check_header(&file.schema, file.version, &file.time.unit, &source)?;
        match file.form {
            Form::Polynomial => {
                if let Some(m) = &file.matrices {
                    return Err(PlantError::FormMismatch {
                        key: "matrices",
                        form: "polynomial",
                        src: source(),
                        at: m.span().into(),
                    });
                }
                build(file, &source)
            }
            // Read above, by `expr/file.rs`.
            Form::Expr => super::expr::from_file(text, origin),
            Form::Lti => {
                if let Some(e) = &file.equation {
                    return Err(PlantError::FormMismatch {
                        key: "equation",
                        form: "lti",
                        src: source(),
                        at: e.span().into(),
                    });
                }
                let Some(matrices) = file.matrices else {
                    return Err(PlantError::MissingKey {
                        file: source().name().to_owned(),
                        key: "matrices",
                        form: "lti",
                    });
                };
                super::lti::build(
                    super::lti::Declared {
                        name: file.name,
                        description: file.description,
                        states: file.state,
                        inputs: file.input.0,
                        disturbances: file.disturbance.0,
                        outputs: file.output.0,
                    },
                    matrices,
                    &source,
                )
            }
        }
    }
}

fn unknown_preset(name: &str) -> PlantError {
    PlantError::UnknownPreset {
        name: name.to_owned(),
        presets: Plant::preset_names()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// Names in exponent-vector order (`x_1..x_n, u_1..u_m, w_1..w_p`), checked distinct.
pub(super) fn variable_names<'a>(
    states: &'a [Variable],
    inputs: &'a [Variable],
    disturbances: &'a [Variable],
) -> Result<Vec<&'a str>, PlantError> {
    let names: Vec<&str> = states
        .iter()
        .chain(inputs)
        .chain(disturbances)
        .map(|s| s.name.as_str())
        .collect();
    for (i, name) in names.iter().enumerate() {
        if names.iter().skip(i + 1).any(|other| other == name) {
            return Err(PlantError::DuplicateVariable {
                name: (*name).to_owned(),
            });
        }
    }
    Ok(names)
}

fn build(file: PlantFile, source: &dyn Fn() -> NamedSource<String>) -> Result<Plant, PlantError> {
    let states: Vec<Variable> = file.state.into_iter().map(Variable::from).collect();
    let inputs: Vec<Variable> = file.input.0.into_iter().map(Variable::from).collect();
    let disturbances: Vec<Variable> = file.disturbance.0.into_iter().map(Variable::from).collect();
    let n = states.len();
    let m = inputs.len();
    let vars = n + m + disturbances.len();
    let names = variable_names(&states, &inputs, &disturbances)?;
    let Some(equations) = file.equation else {
        return Err(PlantError::MissingKey {
            file: source().name().to_owned(),
            key: "equation",
            form: "polynomial",
        });
    };
    let equations = equations.into_inner();
    let index_of = |name: &str, equation: &str| -> Result<usize, PlantError> {
        names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| PlantError::UnknownVariable {
                name: name.to_owned(),
                equation: equation.to_owned(),
                known: names
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    };

    for s in &states {
        let count = equations.iter().filter(|e| e.state == s.name).count();
        if count != 1 {
            return Err(PlantError::EquationCount {
                state: s.name.clone(),
                count,
            });
        }
    }

    let mut terms = Vec::new();
    for eq in &equations {
        let row = index_of(&eq.state, &eq.state)?;
        if row >= n {
            // An equation for the input or the disturbance.
            return Err(PlantError::UnknownVariable {
                name: eq.state.clone(),
                equation: eq.state.clone(),
                known: names
                    .iter()
                    .take(n)
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        for (k, t) in eq.terms.iter().enumerate() {
            let mut exponents = vec![0u32; vars];
            for (var, power) in &t.powers {
                let j = index_of(var, &eq.state)?;
                if let Some(e) = exponents.get_mut(j) {
                    *e = *power;
                }
            }
            if !t.coefficient.is_finite() {
                return Err(PlantError::NonFiniteCoefficient {
                    label: t.label.clone().unwrap_or_else(|| format!("#{}", k + 1)),
                    equation: eq.state.clone(),
                });
            }
            terms.push(Term {
                row,
                coefficient: t.coefficient,
                exponents,
                label: t.label.clone(),
            });
        }
    }

    let known_in = |range: std::ops::Range<usize>| {
        names
            .get(range)
            .unwrap_or_default()
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut outputs = Vec::new();
    for out in file.output.0 {
        let Some(weights) = out.coefficients else {
            return Err(PlantError::MissingKey {
                file: source().name().to_owned(),
                key: "output.coefficients",
                form: "polynomial",
            });
        };
        let mut coefficients = vec![0.0; n];
        for (name, weight) in weights.get_ref() {
            let j = index_of(name, "output")?;
            match coefficients.get_mut(j) {
                Some(c) => *c = *weight,
                None => {
                    return Err(PlantError::UnknownVariable {
                        name: name.clone(),
                        equation: "output".to_owned(),
                        known: known_in(0..n),
                    });
                }
            }
        }
        let mut feedthrough = Vec::new();
        if let Some(weights) = &out.feedthrough {
            feedthrough = vec![0.0; m];
            for (name, weight) in weights {
                let slot = index_of(name, &out.name)?
                    .checked_sub(n)
                    .and_then(|j| feedthrough.get_mut(j));
                match slot {
                    Some(d) => *d = *weight,
                    None => {
                        return Err(PlantError::UnknownVariable {
                            name: name.clone(),
                            equation: out.name.clone(),
                            known: known_in(n..n + m),
                        });
                    }
                }
            }
        }
        outputs.push(Output {
            variable: Variable {
                name: out.name,
                unit: out.unit,
                description: out.description,
                range: None,
            },
            coefficients,
            feedthrough,
        });
    }
    Plant::with_signals(
        file.name,
        file.description,
        states,
        inputs,
        disturbances,
        outputs,
        terms,
    )
}
