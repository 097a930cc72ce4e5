//! References and rename: a byte offset → every span that names the same declaration, and a
//! new name → the edits that rename it, or the reason it is refused.
//!
//! The language has one namespace for signals, params, consts, lets and specs, and no local
//! bindings, so a name refers to the declaration that declares the same text. Units have a
//! namespace of their own and are not [`Hit::Name`]s, so they are never renamed by accident.

use super::error::RenameRefusal;
use super::navigate::{self, Hit};
use crate::span::{Source, Span};
use crate::syntax::{self, KEYWORDS, Parsed};

/// The declared name under `offset`: the span the cursor is on and its declaration's name.
fn declared_name_at(src: &Source, parsed: &Parsed, offset: usize) -> Option<(Span, Span)> {
    let Hit::Name(at) = navigate::hit_at(src, parsed, offset)? else {
        return None;
    };
    let decl = navigate::declaration(src, parsed, navigate::text(src, at))?;
    Some((at, decl.name()?.span))
}

/// Every span naming `name` (declarations and uses), in source order.
fn occurrences(src: &Source, parsed: &Parsed, name: &str) -> Vec<Span> {
    let mut all = Vec::new();
    for decl in &parsed.file.decls {
        navigate::hits(src, decl, &mut all);
    }
    let mut spans: Vec<Span> = all
        .into_iter()
        .filter_map(|h| match h {
            Hit::Name(s) if navigate::text(src, s) == name => Some(s),
            _ => None,
        })
        .collect();
    spans.sort_by_key(|s| s.start);
    spans
}

/// The spans that refer to the declaration of the name under `offset`, with the
/// declaration's own name when `include_declaration`; `None` when no declared name is there.
pub(crate) fn references(
    src: &Source,
    parsed: &Parsed,
    offset: usize,
    include_declaration: bool,
) -> Option<Vec<Span>> {
    let (at, declared) = declared_name_at(src, parsed, offset)?;
    let mut spans = occurrences(src, parsed, navigate::text(src, at));
    if !include_declaration {
        spans.retain(|s| *s != declared);
    }
    Some(spans)
}

/// The span of the name a rename at `offset` would change.
pub(crate) fn prepare(src: &Source, parsed: &Parsed, offset: usize) -> Option<Span> {
    declared_name_at(src, parsed, offset).map(|(at, _)| at)
}

/// The spans to replace with `new_name` to rename the declaration under `offset`.
///
/// Refused when nothing declared is there, when `new_name` is not a name the grammar reads
/// (a keyword, a digit first, too long), or when another declaration already has it: the
/// renamed file would not mean the same, or would not parse.
pub(crate) fn rename(
    src: &Source,
    parsed: &Parsed,
    offset: usize,
    new_name: &str,
) -> Result<Vec<Span>, RenameRefusal> {
    let (at, _) = declared_name_at(src, parsed, offset).ok_or(RenameRefusal::NothingHere)?;
    let old = navigate::text(src, at);
    if new_name == old {
        return Ok(Vec::new());
    }
    if KEYWORDS.contains(&new_name) {
        return Err(RenameRefusal::Keyword);
    }
    if !is_name(new_name) {
        return Err(RenameRefusal::NotAName);
    }
    if navigate::declaration(src, parsed, new_name).is_some() {
        return Err(RenameRefusal::Clash);
    }
    Ok(occurrences(src, parsed, old))
}

/// Whether the parser reads `text` as one name: the grammar's own judgement (its `ident` rule,
/// its keyword and length checks), asked through a one-line declaration.
fn is_name(text: &str) -> bool {
    let probe = format!("let {text} = true;");
    let parsed = syntax::parse(&Source::new("rename", probe.as_str()));
    let Some(name) =
        parsed
            .errors
            .is_empty()
            .then_some(())
            .and_then(|()| match parsed.file.decls.as_slice() {
                [decl] => decl.name(),
                _ => None,
            })
    else {
        return false;
    };
    probe.get(name.span.start as usize..name.span.end as usize) == Some(text)
}

#[cfg(test)]
mod tests {
    use super::is_name;

    #[test]
    fn names_are_what_the_grammar_reads() {
        assert!(is_name("t_start2"));
        assert!(is_name("_x"));
        for bad in ["", "2x", "a b", "a;", "always", "x // c", "°C", "a-b"] {
            assert!(!is_name(bad), "{bad}");
        }
    }
}
