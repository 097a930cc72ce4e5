//! Parsing again after an edit: the previous [`Parsed`] and its text, and the new source →
//! the new [`Parsed`], equal to [`parse`] of the new source, with only the declarations the
//! edit touched given to pest again.
//!
//! A keystroke in a 10 000-line spec changes one declaration; parsing the whole file again
//! spent three quarters of the language server's time after it (issue 27). The text is split
//! again (a byte scan), and a chunk of the new split is reused when it lies in the bytes the
//! edit left alone, before it (same offsets) or after it (offsets moved by the edit's change
//! of length), and the old split had the same chunk there and parsed it to one declaration
//! without errors. A chunk is scanned from a reset state after a top-level `;`, so the same
//! bytes give the same chunk, comments and declaration.

use super::split::{self, Chunk};
use super::{Parsed, blank_comments, build, chunk_parses, error_start, parse};
use crate::span::{Source, Span};
use crate::syntax::ast::{BoundExpr, Decl, DeclKind, Expr, ExprKind};

/// Most chunks parsed one by one before a whole parse is cheaper: a whole parse hands pest
/// runs of many declarations at once, which amortises its set-up per call.
const MAX_CHUNKS_ONE_BY_ONE: usize = 64;

/// The parse of `src`, reusing `old` (the parse of `old_text`) where the edit left the text
/// alone.
pub fn reparse(src: &Source, old: Parsed, old_text: &str) -> Parsed {
    let text: &str = &src.text;
    if u32::try_from(text.len()).is_err() || u32::try_from(old_text.len()).is_err() {
        return parse(src);
    }
    let (new_bytes, old_bytes) = (text.as_bytes(), old_text.as_bytes());
    let prefix = new_bytes
        .iter()
        .zip(old_bytes)
        .take_while(|(a, b)| a == b)
        .count();
    let room = new_bytes.len().min(old_bytes.len()) - prefix;
    let suffix = new_bytes
        .iter()
        .rev()
        .zip(old_bytes.iter().rev())
        .take(room)
        .take_while(|(a, b)| a == b)
        .count();
    let suffix_start = new_bytes.len() - suffix;
    let delta = i64::try_from(new_bytes.len()).unwrap_or(i64::MAX)
        - i64::try_from(old_bytes.len()).unwrap_or(i64::MAX);

    let split = split::split(text);
    let parsable = |c: &Chunk| c.has_code && !c.too_deep;
    // The old declaration each new chunk can take over, if any.
    let reused: Vec<Option<u32>> = split
        .chunks
        .iter()
        .map(|c| {
            let (a, b) = (c.span.start as usize, c.span.end as usize);
            let ends_decl = text.as_bytes().get(b.wrapping_sub(1)) == Some(&b';');
            if !parsable(c) || !ends_decl {
                return None;
            }
            let old_span = if b <= prefix {
                c.span
            } else if a >= suffix_start {
                shifted(c.span, -delta)
            } else {
                return None;
            };
            let at = old
                .chunks
                .binary_search_by_key(&old_span.start, |p| p.span.start)
                .ok()?;
            let before = old.chunks.get(at)?;
            (before.span == old_span).then_some(before.decl).flatten()
        })
        .collect();
    let fresh = split
        .chunks
        .iter()
        .zip(&reused)
        .filter(|(c, r)| parsable(c) && r.is_none())
        .count();
    if fresh > MAX_CHUNKS_ONE_BY_ONE {
        return parse(src);
    }

    let mut old_decls: Vec<Option<Decl>> = old.file.decls.into_iter().map(Some).collect();
    let mut decls = Vec::with_capacity(split.chunks.len());
    let mut errors = split.errors;
    let mut comments = split.comments.iter().peekable();
    for (chunk, reuse) in split.chunks.iter().zip(reused) {
        if !parsable(chunk) {
            continue;
        }
        if let Some(mut decl) = reuse.and_then(|i| old_decls.get_mut(i as usize)?.take()) {
            if chunk.span.start as usize >= suffix_start {
                shift_decl(&mut decl, delta);
            }
            decls.push(decl);
            continue;
        }
        let (a, b) = (chunk.span.start as usize, chunk.span.end as usize);
        let Some(chunk_text) = blank_comments(text, a, b, &mut comments) else {
            continue;
        };
        match build::parse_decl(&chunk_text, a, text.len()) {
            Ok(decl) => decls.extend(decl),
            Err(e) => errors.push(e),
        }
    }
    errors.sort_by_key(error_start);
    let chunks = chunk_parses(&split.chunks, &decls, &errors);
    Parsed {
        file: crate::syntax::ast::File { decls },
        errors,
        comments: split.comments,
        chunks,
    }
}

/// `span` moved by `delta` bytes (which keeps it inside the text it was computed for).
fn shifted(span: Span, delta: i64) -> Span {
    let at = |o: u32| u32::try_from(i64::from(o) + delta).unwrap_or(u32::MAX);
    Span {
        start: at(span.start),
        end: at(span.end),
    }
}

/// Moves every span of a declaration by `delta` bytes.
fn shift_decl(decl: &mut Decl, delta: i64) {
    let s = |span: &mut Span| *span = shifted(*span, delta);
    s(&mut decl.span);
    let mut stack: Vec<&mut Expr> = Vec::new();
    match &mut decl.kind {
        DeclKind::Period(e) => stack.push(e),
        DeclKind::Signal {
            name, unit, range, ..
        } => {
            s(&mut name.span);
            if let Some(u) = unit {
                s(&mut u.span);
            }
            if let Some((lo, hi)) = range {
                stack.extend([lo, hi]);
            }
        }
        DeclKind::Value {
            name, unit, value, ..
        } => {
            s(&mut name.span);
            if let Some(u) = unit {
                s(&mut u.span);
            }
            stack.push(value);
        }
        DeclKind::Let { name, body } | DeclKind::Spec { name, body } => {
            s(&mut name.span);
            stack.push(body);
        }
        DeclKind::Unit { name, value } => {
            s(&mut name.span);
            stack.push(value);
        }
    }
    // An explicit stack, not recursion: a formula nested thousands deep is valid input.
    while let Some(e) = stack.pop() {
        s(&mut e.span);
        match &mut e.kind {
            ExprKind::Number { digits, unit, .. } => {
                s(digits);
                if let Some(u) = unit {
                    s(&mut u.span);
                }
            }
            ExprKind::Bool(_) => {}
            ExprKind::Name(id) => s(&mut id.span),
            ExprKind::Paren(x) | ExprKind::Neg(x) | ExprKind::Not(x) => stack.push(x),
            ExprKind::Arith { first, rest } => {
                stack.push(first);
                stack.extend(rest.iter_mut().map(|(_, x)| x));
            }
            ExprKind::Compare {
                lhs, op_at, rhs, ..
            } => {
                s(op_at);
                stack.extend([lhs.as_mut(), rhs.as_mut()]);
            }
            ExprKind::Implies(lhs, rhs) | ExprKind::Iff(lhs, rhs) => {
                stack.extend([lhs.as_mut(), rhs.as_mut()]);
            }
            ExprKind::And(xs) | ExprKind::Or(xs) => stack.extend(xs.iter_mut()),
            ExprKind::Temporal1 { interval, body, .. } => {
                s(&mut interval.span);
                for b in [&mut interval.lo, &mut interval.hi] {
                    match b {
                        BoundExpr::End(at) => s(at),
                        BoundExpr::Expr(x) => stack.push(x),
                    }
                }
                stack.push(body);
            }
            ExprKind::Temporal2 {
                interval, lhs, rhs, ..
            } => {
                s(&mut interval.span);
                for b in [&mut interval.lo, &mut interval.hi] {
                    match b {
                        BoundExpr::End(at) => s(at),
                        BoundExpr::Expr(x) => stack.push(x),
                    }
                }
                stack.extend([lhs.as_mut(), rhs.as_mut()]);
            }
        }
    }
}
