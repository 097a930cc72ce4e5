//! Plant files (TOML, schema `stlc.plant` version 1, documented in docs/plant.md) and the
//! built-in presets: text → [`Plant`].

use std::collections::BTreeMap;
use std::path::Path;

use miette::{NamedSource, SourceSpan};
use serde::Deserialize;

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
];

/// The preset used when no `--plant` is given.
pub const DEFAULT_PRESET: &str = "reconstructed";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileVariable {
    name: String,
    unit: String,
    #[serde(default)]
    description: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileOutput {
    name: String,
    unit: String,
    #[serde(default)]
    description: String,
    /// State name → weight.
    coefficients: BTreeMap<String, f64>,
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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlantFile {
    name: String,
    #[serde(default)]
    description: String,
    schema: String,
    version: u32,
    time: FileTime,
    state: Vec<FileVariable>,
    input: FileVariable,
    disturbance: FileVariable,
    output: FileOutput,
    equation: Vec<FileEquation>,
}

impl From<FileVariable> for Variable {
    fn from(v: FileVariable) -> Self {
        Variable {
            name: v.name,
            unit: v.unit,
            description: v.description,
        }
    }
}

impl Plant {
    /// A built-in preset by name (`reconstructed`, `table-a`).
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
        let text = std::fs::read_to_string(path).map_err(|source| PlantError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Plant::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses plant-file text; `origin` names it in diagnostics.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Plant, PlantError> {
        let file: PlantFile = toml::from_str(text).map_err(|e| PlantError::Syntax {
            message: e.message().to_owned(),
            src: NamedSource::new(origin, text.to_owned()),
            at: e.span().map(SourceSpan::from),
        })?;
        if file.schema != SCHEMA || file.version != SCHEMA_VERSION {
            return Err(PlantError::Schema {
                schema: file.schema,
                version: file.version,
            });
        }
        if file.time.unit != "s" {
            return Err(PlantError::Syntax {
                message: format!("time unit `{}` is not supported, use `s`", file.time.unit),
                src: NamedSource::new(origin, text.to_owned()),
                at: None,
            });
        }
        build(file)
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

fn build(file: PlantFile) -> Result<Plant, PlantError> {
    let states: Vec<Variable> = file.state.into_iter().map(Variable::from).collect();
    let input = Variable::from(file.input);
    let disturbance = Variable::from(file.disturbance);
    let n = states.len();

    // Variable names in exponent-vector order: x_1..x_n, u, w.
    let names: Vec<&str> = states
        .iter()
        .map(|s| s.name.as_str())
        .chain([input.name.as_str(), disturbance.name.as_str()])
        .collect();
    for (i, name) in names.iter().enumerate() {
        if names.iter().skip(i + 1).any(|other| other == name) {
            return Err(PlantError::DuplicateVariable {
                name: (*name).to_owned(),
            });
        }
    }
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
        let count = file.equation.iter().filter(|e| e.state == s.name).count();
        if count != 1 {
            return Err(PlantError::EquationCount {
                state: s.name.clone(),
                count,
            });
        }
    }

    let mut terms = Vec::new();
    for eq in &file.equation {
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
            let mut exponents = vec![0u32; n + 2];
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

    let mut coefficients = vec![0.0; n];
    for (name, weight) in &file.output.coefficients {
        let j = index_of(name, "output")?;
        match coefficients.get_mut(j) {
            Some(c) => *c = *weight,
            None => {
                return Err(PlantError::UnknownVariable {
                    name: name.clone(),
                    equation: "output".to_owned(),
                    known: names
                        .iter()
                        .take(n)
                        .map(|n| format!("`{n}`"))
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        }
    }
    let output = Output {
        variable: Variable {
            name: file.output.name,
            unit: file.output.unit,
            description: file.output.description,
        },
        coefficients,
    };
    Plant::new(
        file.name,
        file.description,
        states,
        input,
        disturbance,
        output,
        terms,
    )
}
