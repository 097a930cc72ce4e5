//! Configuration from the client: the JSON of `initializationOptions` or of
//! `workspace/didChangeConfiguration` → the [`CheckOptions`] documents are checked with, and
//! the lint levels the diagnostics are shown at.
//!
//! The settings mirror `stlc check`'s flags, and are applied on top of the command line's
//! (`stlc lsp --param ...`):
//!
//! ```json
//! { "stlc": { "params": { "t_start": 300 }, "end": "20 min",
//!             "lints": { "strict_inequality": "allow", "unused_declaration": "deny" } } }
//! ```
//!
//! The `stlc` wrapper is optional (VS Code sends it, a bare object is read the same way).

use std::collections::BTreeMap;

use serde::Deserialize;
use thiserror::Error;

use crate::check::{CheckOptions, allow};
use crate::syntax::{self, TimeLiteralError};

/// The section of the client's settings that belongs to this server.
const SECTION: &str = "stlc";

/// The settings as the client writes them. Unknown keys are ignored: a client sends its whole
/// `stlc` section, which holds its own settings too (the VS Code client's `path`).
#[derive(Debug, Default, Deserialize)]
#[serde(default)]
struct Settings {
    /// `--param NAME=VALUE` for each entry (value in the param's declared unit).
    params: BTreeMap<String, f64>,
    /// `--end`: the run's length, a time literal (`"20 min"`).
    end: Option<String>,
    /// Each lint's level, by short name or code.
    lints: BTreeMap<String, LintLevel>,
}

/// What becomes of a lint's warnings.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum LintLevel {
    /// Not reported (`--allow`).
    Allow,
    /// Reported as a warning (the default; undoes an `--allow` of the command line).
    Warn,
    /// Reported as an error.
    Deny,
}

/// How lints are shown beyond what the checker decides (it knows only allowed or not).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct Levels {
    /// Lints whose warnings are shown as errors, by short name.
    pub(crate) deny: Vec<&'static str>,
}

/// Why the client's settings were refused (the previous ones stay in force).
#[derive(Debug, Error)]
pub enum SettingsError {
    /// Not the shape above: an unknown key, a string where a number belongs.
    #[error("the settings do not decode")]
    Decode(#[source] serde_json::Error),
    /// `"end"` is not a time literal.
    #[error("`end`")]
    End(#[source] TimeLiteralError),
    /// A key of `"lints"` that names no lint.
    #[error("`{name}` is not a lint; {help}")]
    UnknownLint {
        /// The key as written.
        name: String,
        /// The nearest lint, or the list of lints.
        help: String,
    },
}

/// The options and levels of `value` applied on top of the command line's `base`; a null
/// or empty value gives `base` itself.
pub(crate) fn resolve(
    base: &CheckOptions,
    value: &serde_json::Value,
) -> Result<(CheckOptions, Levels), SettingsError> {
    let value = value.get(SECTION).unwrap_or(value);
    let settings: Settings = if value.is_null() {
        Settings::default()
    } else {
        Settings::deserialize(value).map_err(SettingsError::Decode)?
    };
    let mut options = base.clone();
    // Later overrides of one param win in the checker, so the client's come after the
    // command line's.
    options.params.extend(settings.params);
    if let Some(end) = &settings.end {
        options.end_s = Some(syntax::parse_time_literal(end).map_err(SettingsError::End)?);
    }
    let mut levels = Levels::default();
    for (written, level) in &settings.lints {
        let name = allow::lint_name(written).ok_or_else(|| SettingsError::UnknownLint {
            name: written.clone(),
            help: allow::unknown_lint_help(written),
        })?;
        options.allow.retain(|a| *a != name);
        match level {
            LintLevel::Allow => options.allow.push(name),
            LintLevel::Warn => {}
            LintLevel::Deny => levels.deny.push(name),
        }
    }
    Ok((options, levels))
}
