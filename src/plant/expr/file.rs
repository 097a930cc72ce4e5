//! The TOML schema of `form = "expr"` plant files (docs/plant.md) → [`Plant`]: the
//! declarations with their units, the `[constants]` table, one `[[equation]]` per state
//! (`der = "..."`, the state's time derivative) and output expressions.

use std::collections::BTreeMap;
use std::sync::Arc;

use miette::{NamedSource, SourceSpan};
use serde::Deserialize;
use toml::Spanned;

use super::error::ExprError;
use super::parse::{parse, shown};
use super::tape::{self, Program};
use super::units::{self, Checked, Quantity, UnitCheck, UnitFault};
use super::{ExprField, Placement, Resolved};
use crate::plant::error::PlantError;
use crate::plant::file::{OneOrMany, check_header, variable_names};
use crate::plant::model::{Field, Output, Plant, Variable};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExprTime {
    unit: String,
}

/// A state, an input or a disturbance.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExprVariable {
    name: String,
    unit: Spanned<String>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    range: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExprOutput {
    name: String,
    unit: Spanned<String>,
    #[serde(default)]
    description: String,
    /// A linear combination of the states (and inputs): `h2`, `0.5 * (h1 + h2)`.
    expr: Spanned<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExprEquation {
    /// The state whose time derivative `der` gives.
    state: Spanned<String>,
    /// `d state / dt`, in the state's unit per second.
    der: Spanned<String>,
}

/// A constant written in full: `g = { value = 981, unit = "cm/s^2" }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConstantTable {
    value: f64,
    #[serde(default)]
    unit: Option<Spanned<String>>,
    #[serde(default)]
    #[expect(dead_code, reason = "read for the schema; for people only")]
    description: String,
}

/// A constant: a plain number (`k = 0.5`) or a table with a unit.
#[derive(Debug)]
struct FileConstant(ConstantTable);

impl<'de> Deserialize<'de> for FileConstant {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = FileConstant;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number or a table `{ value = .., unit = \"..\" }`")
            }
            fn visit_f64<E: serde::de::Error>(self, value: f64) -> Result<Self::Value, E> {
                Ok(FileConstant(ConstantTable {
                    value,
                    unit: None,
                    description: String::new(),
                }))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
                // Integers in a plant file are small physical values; f64 holds them exactly
                // up to 2^53.
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
                self.visit_f64(v as f64)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<Self::Value, A::Error> {
                ConstantTable::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(FileConstant)
            }
        }
        deserializer.deserialize_any(Visitor)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExprPlantFile {
    name: String,
    #[serde(default)]
    description: String,
    schema: String,
    version: u32,
    #[expect(dead_code, reason = "`expr`, read by the form probe in plant/file.rs")]
    form: String,
    time: ExprTime,
    #[serde(default)]
    constants: BTreeMap<String, Spanned<FileConstant>>,
    state: Vec<ExprVariable>,
    input: OneOrMany<ExprVariable>,
    #[serde(default)]
    disturbance: OneOrMany<ExprVariable>,
    output: OneOrMany<ExprOutput>,
    equation: Vec<ExprEquation>,
}

/// The seconds of the time derivative.
const TIME_UNIT: &str = "s";

/// Reads an expression plant file (`form = "expr"`).
pub(crate) fn build(text: &str, origin: &str) -> Result<Plant, PlantError> {
    let source = || NamedSource::new(origin, text.to_owned());
    let file: ExprPlantFile = toml::from_str(text).map_err(|e| PlantError::Syntax {
        message: e.message().to_owned(),
        src: source(),
        at: e.span().map(SourceSpan::from),
    })?;
    check_header(&file.schema, file.version, &file.time.unit, &source)?;

    let unit_of = |unit: &Spanned<String>| -> Result<Quantity, PlantError> {
        units::parse_unit(unit.get_ref()).map_err(|fault| {
            let symbol = match &fault {
                UnitFault::Unknown { symbol, .. } => symbol.clone(),
                UnitFault::Malformed => unit.get_ref().clone(),
            };
            let help = match fault {
                UnitFault::Unknown {
                    suggestion: Some(s),
                    ..
                } => format!("did you mean `{s}`?"),
                UnitFault::Unknown { .. } => format!(
                    "a unit is a product of powers of {} (e.g. `cm^3/s`), or `1` for a pure number",
                    crate::units::all_symbols()
                ),
                UnitFault::Malformed => {
                    "write a product of powers of known units, e.g. `cm^3/s`, `cm/s^2`, `1/s`, or `1` for a pure number".to_owned()
                }
            };
            PlantError::from(ExprError::UnknownUnit {
                unit: shown(&symbol),
                written: shown(unit.get_ref()),
                help,
                src: source(),
                at: unit.span().into(),
            })
        })
    };
    let declare = |vars: Vec<ExprVariable>| -> Result<Vec<(Variable, Quantity)>, PlantError> {
        vars.into_iter()
            .map(|v| {
                let q = unit_of(&v.unit)?;
                Ok((
                    Variable {
                        name: v.name,
                        unit: v.unit.into_inner(),
                        description: v.description,
                        range: v.range,
                    },
                    q,
                ))
            })
            .collect()
    };
    let states = declare(file.state)?;
    let inputs = declare(file.input.0)?;
    let disturbances = declare(file.disturbance.0)?;
    let n = states.len();
    let m = inputs.len();
    let split =
        |v: Vec<(Variable, Quantity)>| -> (Vec<Variable>, Vec<Quantity>) { v.into_iter().unzip() };
    let (states, state_units) = split(states);
    let (inputs, input_units) = split(inputs);
    let (disturbances, disturbance_units) = split(disturbances);
    let names = variable_names(&states, &inputs, &disturbances)?;

    // One table of names: the variables in (x, u, w) order, then the constants.
    let mut table: BTreeMap<&str, Resolved> = BTreeMap::new();
    for (index, (name, unit)) in names
        .iter()
        .zip(
            state_units
                .iter()
                .chain(&input_units)
                .chain(&disturbance_units),
        )
        .enumerate()
    {
        table.insert(name, Resolved::Variable { index, unit: *unit });
    }
    for (name, constant) in &file.constants {
        let at: SourceSpan = constant.span().into();
        let c = &constant.get_ref().0;
        if !is_name(name) {
            return Err(PlantError::from(ExprError::BadConstant {
                name: shown(name),
                reason: "is not a name an expression can use (a letter or `_`, then letters, digits or `_`)",
                src: source(),
                at,
            }));
        }
        if !c.value.is_finite() {
            return Err(PlantError::from(ExprError::BadConstant {
                name: shown(name),
                reason: "is not a finite number",
                src: source(),
                at,
            }));
        }
        let unit = c.unit.as_ref().map(unit_of).transpose()?;
        if table
            .insert(
                name,
                Resolved::Constant {
                    value: c.value,
                    unit,
                },
            )
            .is_some()
        {
            return Err(PlantError::DuplicateVariable { name: name.clone() });
        }
    }
    let resolve = |name: &str| table.get(name).copied();
    let help_for = |name: &str| -> String {
        match crate::text::closest(name, table.keys().copied()) {
            Some(s) => format!("did you mean `{s}`?"),
            None => {
                let list = |range: std::ops::Range<usize>| {
                    names
                        .get(range)
                        .unwrap_or_default()
                        .iter()
                        .map(|n| format!("`{n}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let constants: Vec<String> =
                    file.constants.keys().map(|k| format!("`{k}`")).collect();
                format!(
                    "an expression can use the states ({}), the inputs ({}), the disturbances ({}) and the constants ({})",
                    list(0..n),
                    list(n..n + m),
                    list(n + m..names.len()),
                    if constants.is_empty() {
                        "none declared".to_owned()
                    } else {
                        constants.join(", ")
                    }
                )
            }
        }
    };
    let second = units::parse_unit(TIME_UNIT).unwrap_or(Quantity::ONE);

    // Expressions: parsed, resolved, checked and compiled.
    let compile = |expr: &Spanned<String>,
                   context: &str|
     -> Result<(Program, Checked, Placement<'_>), PlantError> {
        let placement = Placement::new(origin, text, expr.get_ref(), expr.span());
        let tree = parse(expr.get_ref(), &placement)?;
        let program = tape::compile(&tree, &resolve).map_err(|u| ExprError::UnknownName {
            name: shown(&u.name),
            context: context.to_owned(),
            help: help_for(&u.name),
            src: source(),
            at: u.at.into(),
        })?;
        let checked = UnitCheck {
            placement: &placement,
            resolve: &resolve,
        }
        .check(&tree)?;
        Ok((program, checked, placement))
    };

    let mut equations: Vec<Option<Program>> = vec![None; n];
    for eq in &file.equation {
        let state = eq.state.get_ref();
        let Some(row) = names.iter().take(n).position(|s| s == state) else {
            return Err(PlantError::from(ExprError::UnknownName {
                name: shown(state),
                context: "the `state` of an `[[equation]]`".to_owned(),
                help: match crate::text::closest(state, names.iter().take(n).copied()) {
                    Some(s) => format!("did you mean `{s}`?"),
                    None => format!(
                        "the states are {}",
                        names
                            .iter()
                            .take(n)
                            .map(|s| format!("`{s}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                },
                src: source(),
                at: eq.state.span().into(),
            }));
        };
        if equations.get(row).is_some_and(Option::is_some) {
            return Err(PlantError::EquationCount {
                state: state.clone(),
                count: file
                    .equation
                    .iter()
                    .filter(|e| e.state.get_ref() == state)
                    .count(),
            });
        }
        let (program, checked, _) =
            compile(&eq.der, &format!("the equation of `{}`", shown(state)))?;
        let state_unit = state_units.get(row).copied().unwrap_or(Quantity::ONE);
        let expected = state_unit.div(second);
        if !units::fits(checked, expected) {
            return Err(PlantError::from(ExprError::EquationUnit {
                what: format!("`der` of `{}`", shown(state)),
                found: describe_checked(checked),
                expected: units::describe(expected),
                src: source(),
                at: eq.der.span().into(),
            }));
        }
        if let Some(slot) = equations.get_mut(row) {
            *slot = Some(program);
        }
    }
    let equations = equations
        .into_iter()
        .zip(&states)
        .map(|(program, s)| {
            program.ok_or_else(|| PlantError::EquationCount {
                state: s.name.clone(),
                count: 0,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;

    let mut outputs = Vec::new();
    for out in file.output.0 {
        let declared = unit_of(&out.unit)?;
        let context = format!("output `{}`", shown(&out.name));
        let (program, checked, placement) = compile(&out.expr, &context)?;
        if !units::fits(checked, declared) {
            return Err(PlantError::from(ExprError::EquationUnit {
                what: context,
                found: describe_checked(checked),
                expected: units::describe(declared),
                src: source(),
                at: out.expr.span().into(),
            }));
        }
        let not_linear = |reason: &'static str, at: crate::span::Span| ExprError::OutputNotLinear {
            output: shown(&out.name),
            reason,
            src: source(),
            at: at.into(),
        };
        let whole = placement.span(0, out.expr.get_ref().len());
        let (weights, offset) = program
            .linear(names.len())
            .map_err(|op| not_linear("is not linear in the states and inputs", program.span(op)))?;
        if weights.iter().skip(n + m).any(|w| *w != 0.0) {
            return Err(not_linear("depends on a disturbance", whole).into());
        }
        if offset != 0.0 {
            return Err(not_linear("adds a constant to the states and inputs", whole).into());
        }
        let feedthrough: Vec<f64> = weights.get(n..n + m).unwrap_or_default().to_vec();
        outputs.push(Output {
            variable: Variable {
                name: out.name,
                unit: out.unit.into_inner(),
                description: out.description,
                range: None,
            },
            coefficients: weights.get(..n).unwrap_or_default().to_vec(),
            feedthrough: if feedthrough.iter().all(|d| *d == 0.0) {
                Vec::new()
            } else {
                feedthrough
            },
        });
    }

    let state_names: Vec<String> = states.iter().map(|s| s.name.clone()).collect();
    let mut plant = Plant::with_signals(
        file.name,
        file.description,
        states,
        inputs,
        disturbances,
        outputs,
        Vec::new(),
    )?;
    plant.field = Field::Expr(Arc::new(ExprField {
        equations,
        states: state_names,
        origin: origin.to_owned(),
        text: Arc::from(text),
    }));
    Ok(plant)
}

fn describe_checked(checked: Checked) -> String {
    match checked {
        Checked::Free => "a plain number".to_owned(),
        Checked::Unit(q) => units::describe(q),
    }
}

/// Whether `name` can be written in an expression.
fn is_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}
