//! The `check` pass: AST → [`hir::Spec`] (names resolved, bool vs real typed, units
//! converted, linearity checked, params substituted, `let`s inlined, intervals counted in
//! samples), plus every error and lint warning as [`Diagnostics`].
//!
//! Entry point: [`check_source`] (parse and check one source text).

pub mod allow;
mod bounds;
mod deps;
pub mod error;
mod eval;
mod horizon;
pub mod lint;
mod value;

use rustc_hash::FxHashMap as HashMap;

#[cfg(feature = "cli")]
pub(crate) use horizon::ShowReach;
pub use horizon::{Horizon, Reach, horizon, horizons};

use crate::diag::{Diagnostics, Suggestion};
use crate::hir;
use crate::span::{Source, Span};
use crate::syntax::{self, ast};
use crate::text::closest;
use crate::units;
use value::Value;

/// Options of a check.
#[derive(Clone, Debug, Default)]
pub struct CheckOptions {
    /// `param` overrides: name and value in the param's declared unit.
    pub params: Vec<(String, f64)>,
    /// Lints allowed for the whole run (`--allow CODE`), by short name (`strict_inequality`);
    /// [`allow::lint_name`] turns a code as written into one. Declarations allow lints with a
    /// `// stlc: allow(...)` comment ([`allow`]).
    pub allow: Vec<&'static str>,
    /// The run length in seconds (`--end`), for the lint that compares spec horizons with
    /// it; `None` when there is no run to compare with.
    pub end_s: Option<f64>,
}

/// The result of a check: the spec when there are no errors, and all diagnostics.
#[derive(Debug)]
pub struct Checked {
    /// The checked spec; `Some` iff `diagnostics` has no errors.
    pub spec: Option<hir::Spec>,
    /// Errors and warnings, sorted by position.
    pub diagnostics: Diagnostics,
}

/// Parses and checks `src`.
pub fn check_source(src: &Source, opts: &CheckOptions) -> Checked {
    check_parsed(src, &syntax::parse(src), opts)
}

/// Checks `src` as [`check_source`] does, from its parse (kept by a caller that parses
/// again after each edit, [`syntax::reparse`]).
pub fn check_parsed(src: &Source, parsed: &syntax::Parsed, opts: &CheckOptions) -> Checked {
    let mut diagnostics = Diagnostics::new();
    let syntax_ok = parsed.errors.is_empty();
    for e in &parsed.errors {
        diagnostics.error(e.clone());
    }
    let (spec, more) = check_file(&src.text, &parsed.file, opts, syntax_ok);
    diagnostics.extend(more);
    diagnostics.sort();
    let spec = if diagnostics.has_errors() { None } else { spec };
    Checked { spec, diagnostics }
}

/// Checks a parsed file. Lints run only when there are no errors at all (`lint`).
fn check_file(
    text: &str,
    file: &ast::File,
    opts: &CheckOptions,
    lint: bool,
) -> (Option<hir::Spec>, Diagnostics) {
    let mut c = Checker::new(text, &file.decls);
    c.declare();
    c.apply_overrides(opts);
    let order = deps::order(text, &file.decls, &c.names, c.period_decl, &mut c.diags);
    for &i in &order.order {
        c.eval_decl(i);
    }
    let has_errors = c.diags.has_errors();
    let spec = c.finish();
    let mut diags = std::mem::take(&mut c.diags);
    if lint && !has_errors {
        let ctx = lint::LintContext {
            text,
            decls: &file.decls,
            spec: &spec,
            used: &order.used,
            interval_spans: &c.interval_spans,
            operator_spans: &c.operator_spans,
            end_s: opts.end_s,
        };
        lint::run(&ctx, &mut diags);
        allow::apply(text, &file.decls, &opts.allow, &mut diags);
    }
    (Some(spec), diags)
}

/// What evaluating a declaration produced.
#[derive(Clone, Debug)]
enum State {
    /// Not (yet) evaluated: on a cycle, or behind one.
    Todo,
    /// Evaluated.
    Done(Value),
}

/// The checker's state for one file.
pub(crate) struct Checker<'a> {
    text: &'a str,
    decls: &'a [ast::Decl],
    /// Name → declaration index (the first declaration of that name).
    names: HashMap<&'a str, usize>,
    state: Vec<State>,
    /// Signal id of each signal declaration.
    signal_of: Vec<Option<hir::SignalId>>,
    signals: Vec<hir::Signal>,
    signal_units: Vec<Option<units::Resolved>>,
    /// The spec's own units (`unit rpm = ...;`), by symbol.
    declared_units: HashMap<String, units::Resolved>,
    /// Signals whose declared unit is unknown (their uses are not checked further).
    bad_unit: Vec<bool>,
    period_decl: Option<usize>,
    period_s: Option<f64>,
    overrides: HashMap<usize, f64>,
    /// Param slots by declaration index.
    params: Vec<(usize, hir::Param)>,
    formulas: Vec<hir::FormulaNode>,
    requirements: Vec<hir::Requirement>,
    /// The written interval of each temporal node (for lints).
    interval_spans: Vec<(hir::FormulaId, Span)>,
    /// The written operator of each predicate, in formula order (for lints' quick fixes).
    operator_spans: Vec<(hir::FormulaId, Span)>,
    diags: Diagnostics,
    /// How many more unknown names get a "did you mean" (see [`MAX_SUGGESTIONS`]).
    suggestions_left: usize,
}

/// Unknown names per file that get a "did you mean" search over all declared names; beyond
/// that the search would make a file of many typos quadratic to check.
const MAX_SUGGESTIONS: usize = 100;

impl<'a> Checker<'a> {
    fn new(text: &'a str, decls: &'a [ast::Decl]) -> Self {
        Checker {
            text,
            decls,
            names: HashMap::with_capacity_and_hasher(decls.len(), Default::default()),
            state: vec![State::Todo; decls.len()],
            signal_of: vec![None; decls.len()],
            signals: Vec::new(),
            signal_units: Vec::new(),
            declared_units: HashMap::default(),
            bad_unit: Vec::new(),
            period_decl: None,
            period_s: None,
            overrides: HashMap::default(),
            params: Vec::new(),
            formulas: Vec::new(),
            requirements: Vec::new(),
            interval_spans: Vec::new(),
            operator_spans: Vec::new(),
            diags: Diagnostics::new(),
            suggestions_left: MAX_SUGGESTIONS,
        }
    }

    /// The source text of a span.
    fn src(&self, span: Span) -> &'a str {
        self.text
            .get(span.start as usize..span.end as usize)
            .unwrap_or("")
    }

    /// Registers names, signals and the period; reports duplicates.
    fn declare(&mut self) {
        let decls = self.decls;
        self.declare_units();
        for (i, decl) in decls.iter().enumerate() {
            if let ast::DeclKind::Period(_) = decl.kind {
                match self.period_decl.and_then(|p| decls.get(p)) {
                    Some(first) => self.diags.error(error::DuplicatePeriod {
                        at: decl.span,
                        first: first.span,
                    }),
                    None => self.period_decl = Some(i),
                }
            }
            let Some(name) = decl.name() else { continue };
            let text = self.src(name.span);
            if let Some(&first) = self.names.get(text) {
                let first = decls
                    .get(first)
                    .and_then(ast::Decl::name)
                    .map_or(name.span, |n| n.span);
                self.diags.error(error::DuplicateDeclaration {
                    name: text.to_owned(),
                    at: name.span,
                    first,
                });
                continue;
            }
            self.names.insert(text, i);
            if let ast::DeclKind::Signal { role, unit, .. } = &decl.kind {
                let resolved = unit.and_then(|u| self.unit(u));
                self.bad_unit.push(unit.is_some() && resolved.is_none());
                let unit = resolved;
                let id = hir::SignalId(u32::try_from(self.signals.len()).unwrap_or(u32::MAX));
                if let Some(slot) = self.signal_of.get_mut(i) {
                    *slot = Some(id);
                }
                self.signals.push(hir::Signal {
                    name: text.to_owned(),
                    role: *role,
                    unit: unit.as_ref().map(|u| u.symbol.to_string()),
                    range: None,
                    span: decl.span,
                });
                self.signal_units.push(unit);
            }
        }
        if self.period_decl.is_none() {
            self.diags.error(error::MissingPeriod {
                at: Span::new(0, 0),
            });
        }
    }

    /// Resolves unit text (a table symbol, a product of powers, or a declared unit),
    /// reporting unknown symbols and malformed products.
    fn unit(&mut self, u: ast::UnitName) -> Option<units::Resolved> {
        let text = self.src(u.span);
        let declared = &self.declared_units;
        match units::resolve(text, &|s| declared.get(s).cloned()) {
            Ok(found) => Some(found),
            Err(units::UnitFault::Unknown { symbol, suggestion }) => {
                let mut help = match &suggestion {
                    Some(s) => format!("did you mean `{s}`? known units: {}", units::all_symbols()),
                    None => format!("known units: {}", units::all_symbols()),
                };
                if symbol != text {
                    help.push_str(&format!(
                        "; `{text}` is read as one unit, a product of symbols (to divide by a name, put spaces around `/`)"
                    ));
                } else if suggestion.is_none() {
                    help.push_str(&format!(
                        "; or declare it in the spec, e.g. `unit {symbol} = 0.3048 m;`"
                    ));
                }
                // A machine fix only when the whole unit is the unknown symbol: in a product
                // the help names the factor, not an edit of the written text.
                let fixes = suggestion
                    .filter(|_| symbol == text)
                    .map(|s| Suggestion {
                        span: u.span,
                        replacement: s.to_owned(),
                    })
                    .into_iter()
                    .collect();
                self.diags.error_suggesting(
                    error::UnknownUnit {
                        unit: symbol.clone(),
                        at: u.span,
                        help,
                    },
                    fixes,
                );
                None
            }
            Err(units::UnitFault::Malformed) => {
                self.diags.error(error::UnknownUnit {
                    unit: text.to_owned(),
                    at: u.span,
                    help: "a unit is a product of symbols with integer powers, e.g. `m/s`, `cm^3/s` or `kW·h`".to_owned(),
                });
                None
            }
        }
    }

    /// Evaluates the spec's `unit` declarations in source order, before any unit is used:
    /// each is a positive constant in known units or in units declared above it.
    fn declare_units(&mut self) {
        let decls = self.decls;
        for decl in decls {
            let ast::DeclKind::Unit { name, value } = &decl.kind else {
                continue;
            };
            let symbol = self.src(name.span);
            let problem = if let Some(known) = units::lookup(symbol) {
                Some(format!(
                    "`{symbol}` is already a unit ({}, `{}`)",
                    known.dim, known.symbol
                ))
            } else if symbol.contains(['/', '·', '^']) {
                Some(format!(
                    "`{symbol}` is a product of units, not a new symbol"
                ))
            } else if self.declared_units.contains_key(symbol) {
                Some(format!("the unit `{symbol}` is declared twice"))
            } else {
                None
            };
            if let Some(problem) = problem {
                self.diags.error(error::BadUnitDeclaration {
                    problem,
                    at: name.span,
                    help: "name the new unit with a symbol of its own, e.g. `unit rpm = 0.10471975512 rad/s;`".to_owned(),
                });
                continue;
            }
            if let Some(at) = deps::first_name(value) {
                self.diags.error(error::BadUnitDeclaration {
                    problem: "a unit's value refers to a name".to_owned(),
                    at,
                    help: "write it in numbers and units, e.g. `unit ft = 0.3048 m;`".to_owned(),
                });
                continue;
            }
            let Some(v) = self.constant(value, "a unit's value") else {
                continue;
            };
            let problem = if !(v.constant > 0.0 && v.constant.is_finite()) {
                Some((
                    "a unit's value must be a positive, finite quantity",
                    "write how much one of the new unit is in known units, e.g. `unit ft = 0.3048 m;`",
                ))
            } else if v.dim.celsius != 0 {
                Some((
                    "a scale of °C other than °C itself needs an offset, which a linear predicate cannot carry",
                    "convert the values to a known unit instead (`degC`, `K`)",
                ))
            } else {
                None
            };
            if let Some((problem, help)) = problem {
                self.diags.error(error::BadUnitDeclaration {
                    problem: problem.to_owned(),
                    at: value.span,
                    help: help.to_owned(),
                });
                continue;
            }
            self.declared_units.insert(
                symbol.to_owned(),
                units::Resolved {
                    symbol: std::borrow::Cow::Owned(symbol.to_owned()),
                    dim: v.dim,
                    factor: v.constant,
                },
            );
        }
    }

    /// Validates `--param` overrides against the declared params.
    fn apply_overrides(&mut self, opts: &CheckOptions) {
        for (name, value) in &opts.params {
            let decl = self.names.get(name.as_str()).copied();
            match decl.and_then(|i| self.decls.get(i).map(|d| (i, d))) {
                Some((
                    i,
                    ast::Decl {
                        kind:
                            ast::DeclKind::Value {
                                overridable: true, ..
                            },
                        ..
                    },
                )) => {
                    self.overrides.insert(i, *value);
                }
                found => {
                    let params = self.param_names();
                    let help = match closest(name, params.iter().copied()) {
                        _ if found.is_some() => {
                            format!("declare it as `param {name} = ...;` to make it overridable")
                        }
                        Some(s) => format!("did you mean `{s}`?"),
                        None if params.is_empty() => "this spec declares no params".to_owned(),
                        None => format!(
                            "declared params: {}",
                            params
                                .iter()
                                .map(|p| format!("`{p}`"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    };
                    self.diags.error(error::UnknownParam {
                        name: name.clone(),
                        problem: match found {
                            Some(_) => {
                                format!("`{name}` is not a `param` (only params can be overridden)")
                            }
                            None => "no such param".to_owned(),
                        },
                        decl: found.map(|(_, d)| d.span),
                        help,
                    });
                }
            }
        }
    }

    fn param_names(&self) -> Vec<&'a str> {
        self.decls
            .iter()
            .filter(|d| {
                matches!(
                    d.kind,
                    ast::DeclKind::Value {
                        overridable: true,
                        ..
                    }
                )
            })
            .filter_map(|d| d.name().map(|n| self.src(n.span)))
            .collect()
    }

    /// Pushes a formula node.
    fn push(&mut self, kind: hir::Formula, span: Span) -> hir::FormulaId {
        let id = hir::FormulaId(u32::try_from(self.formulas.len()).unwrap_or(u32::MAX));
        self.formulas.push(hir::FormulaNode { kind, span });
        id
    }

    /// Assembles the spec (also after errors: the caller drops it then).
    fn finish(&mut self) -> hir::Spec {
        let mut params = std::mem::take(&mut self.params);
        params.sort_by_key(|(i, _)| *i);
        // Evaluation follows dependencies; the HIR lists requirements in source order.
        self.requirements.sort_by_key(|r| r.span.start);
        hir::Spec {
            period_s: self.period_s.unwrap_or(1.0),
            signals: std::mem::take(&mut self.signals),
            params: params.into_iter().map(|(_, p)| p).collect(),
            formulas: std::mem::take(&mut self.formulas),
            requirements: std::mem::take(&mut self.requirements),
        }
    }
}
