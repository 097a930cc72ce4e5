//! pest's errors → the [`SyntaxError`]s users read: the location as a [`Span`], the expected
//! rules by [`rule_name`], the offending token quoted, and a help line for common mistakes.

use pest::error::{ErrorVariant, InputLocation};

use super::KEYWORDS;
use super::error::{ParserLimit, SyntaxError, UnexpectedToken};
use super::grammar::{Rule, rule_name};
use crate::span::Span;

/// The one conversion of pest errors: location to [`Span`], expected rules named by
/// [`rule_name`], the offending token quoted, and a help line for common mistakes.
pub(super) fn convert_error(
    e: &pest::error::Error<Rule>,
    text: &str,
    base: usize,
    file_len: usize,
) -> SyntaxError {
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    };
    let positives = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => positives,
        ErrorVariant::CustomError { message } => {
            return ParserLimit {
                reason: message.clone(),
                at: Span::new(base, base + text.len()),
            }
            .into();
        }
    };
    let mut expected: Vec<&'static str> = Vec::new();
    for name in positives.iter().map(|r| rule_name(*r)) {
        if !expected.contains(&name) {
            expected.push(name);
        }
    }
    // "an expression" subsumes its parts, and "a declaration" the end of the file.
    if expected.contains(&"an expression") {
        expected.retain(|e| !matches!(*e, "a name" | "a number"));
    }
    if expected.contains(&"a declaration") {
        expected.retain(|e| *e != "end of file");
    }
    let expected = match expected.split_last() {
        None => "something else".to_owned(),
        Some((last, [])) => (*last).to_owned(),
        Some((last, init)) => format!("{} or {last}", init.join(", ")),
    };
    let rest = text.get(pos..).unwrap_or("");
    let token = token_at(rest);
    let at_file_end = base + pos >= file_len;
    let (found, len) = match token {
        Some(t) => (describe_token(t), t.len()),
        None if at_file_end => ("end of file".to_owned(), 0),
        None => ("end of declaration".to_owned(), 0),
    };
    let before = text.get(..pos).unwrap_or("");
    let help = hint(token.unwrap_or(""), before, &expected);
    UnexpectedToken {
        expected,
        found,
        at: Span::new(base + pos, base + pos + len),
        help,
    }
    .into()
}

/// Longest token quoted in a message, characters; a longer one (a generated identifier) is
/// cut, so that one bad token cannot make megabytes of diagnostics.
const MAX_QUOTED_TOKEN: usize = 40;

/// How a message names a token: quoted, cut when long, and a control character (a NUL byte,
/// an escape that would drive the terminal) by its code point instead of itself.
fn describe_token(token: &str) -> String {
    if let Some(c) = token.chars().next().filter(|c| c.is_control()) {
        return match c {
            '\0' => "a NUL byte (U+0000)".to_owned(),
            '\u{1b}' => "the control character U+001B (ESC)".to_owned(),
            c => format!("the control character U+{:04X}", u32::from(c)),
        };
    }
    if token.chars().count() > MAX_QUOTED_TOKEN {
        let cut: String = token.chars().take(MAX_QUOTED_TOKEN).collect();
        format!("`{cut}…` ({} bytes)", token.len())
    } else {
        format!("`{token}`")
    }
}

/// The token that starts `rest` (a word, a number, or an operator of one or two characters).
fn token_at(rest: &str) -> Option<&str> {
    let first = rest.chars().next()?;
    let end = if first.is_alphanumeric() || first == '_' || first == '.' {
        rest.find(|c: char| !(c.is_alphanumeric() || c == '_' || c == '.'))
            .unwrap_or(rest.len())
    } else {
        const TWO: [&str; 9] = ["!=", "==", "<=", ">=", "->", "&&", "||", "/*", "//"];
        if TWO.iter().any(|t| rest.starts_with(t)) {
            2
        } else {
            first.len_utf8()
        }
    };
    rest.get(..end)
}

/// A help line for a common mistake, from the offending token and the text before it.
pub(super) fn hint(token: &str, before: &str, expected: &str) -> Option<String> {
    let prev_word: &str = before
        .trim_end()
        .rsplit(|c: char| !(c.is_alphanumeric() || c == '_'))
        .next()
        .unwrap_or("");
    let temporal = match prev_word {
        "G" => Some("always"),
        "F" => Some("eventually"),
        "H" => Some("historically"),
        "O" | "P" => Some("once"),
        "U" => Some("until"),
        "R" => Some("release"),
        "S" => Some("since"),
        _ => None,
    };
    if let Some(c) = token.chars().find(|c| !c.is_ascii() && c.is_alphanumeric()) {
        return Some(format!(
            "names are ASCII letters, digits and `_`; `{c}` (U+{:04X}) is not ASCII",
            u32::from(c)
        ));
    }
    match token {
        "[" if temporal.is_some() => temporal.map(|w| {
            format!("temporal operators are words: write `{w}[a, b]` instead of `{prev_word}[a, b]`")
        }),
        "!=" => Some("`!=` is not supported; write `x < a || x > a`".to_owned()),
        "=" => Some("comparisons use `==`; `=` only names a declaration".to_owned()),
        "&" => Some("conjunction is written `&&` or `and`".to_owned()),
        "|" => Some("disjunction is written `||` or `or`".to_owned()),
        t if KEYWORDS.contains(&t) && expected == "a name" => {
            Some(format!("`{t}` is a reserved word; choose another name"))
        }
        "end" => Some("`end` may only be the upper bound of an interval, e.g. `always[0 s, end]`".to_owned()),
        t if expected.contains("`;`") && KEYWORDS.contains(&t) => {
            Some("the previous declaration is probably missing its `;`".to_owned())
        }
        _ if expected == "a declaration" => Some(
            "a declaration starts with `period`, `input`, `output`, `state`, `disturbance`, `param`, `const`, `let`, `spec` or `unit`"
                .to_owned(),
        ),
        _ => None,
    }
}
