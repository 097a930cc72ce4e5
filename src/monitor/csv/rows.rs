//! One row of a trace: the common CSV row parsed where it stands, the general CSV row and the
//! JSON line, cells split in place and numbers parsed from bytes.

use super::Columns;
use crate::monitor::error::{BadJsonLine, BadValue, CsvRead, MissingColumn, MonitorError};

pub(super) fn parse_csv_row(
    line: &[u8],
    path: &str,
    line_no: u64,
    columns: &Columns,
    values: &mut [f64],
) -> Result<f64, MonitorError> {
    let Columns {
        time_name,
        slots,
        names,
        width,
    } = columns;
    let width = *width;
    if let Some((time, _)) = parse_plain_row(line, RowEnd::SliceEnd, slots, width, values) {
        return Ok(time);
    }
    let bad = |column: &str, cell: &[u8]| BadValue {
        path: path.to_owned(),
        line: line_no,
        column: crate::diag::printable(column),
        text: crate::diag::printable(&String::from_utf8_lossy(cell)),
    };
    let mut time = None;
    let mut fields = 0;
    for (field, cell) in split_cells(line).enumerate() {
        fields = field + 1;
        if field == 0 {
            time = Some(parse_finite(cell).ok_or_else(|| bad(time_name, cell))?);
        } else if let Some(&Some(slot)) = slots.get(field) {
            let v = parse_finite(cell)
                .ok_or_else(|| bad(names.get(slot).map_or("", String::as_str), cell))?;
            if let Some(out) = values.get_mut(slot) {
                *out = v;
            }
        }
    }
    if fields != width {
        return Err(CsvRead {
            path: path.to_owned(),
            message: format!("line {line_no} has {fields} fields, but the header has {width}"),
        }
        .into());
    }
    time.ok_or_else(|| bad(time_name, b"").into())
}

/// Where a row handed to [`parse_plain_row`] ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum RowEnd {
    /// The bytes are one line, without its line break.
    SliceEnd,
    /// The bytes are the reader's buffer: the row ends at the first `\n` (or `\r\n`), and a
    /// buffer that ends before it holds only part of the row.
    LineBreak,
}

/// The common row: numbers without spaces or quotes, each followed by a comma or the end
/// of the row. Each number is parsed where it stands and the parser's length takes the
/// place of a search for the next comma; one pass over the bytes. Returns the row's time and
/// the bytes it took (its line break included), or `None` for anything else (spaces, quotes,
/// a bad cell, a wrong number of fields, a row cut by the end of the buffer), which the
/// general path then reads or reports.
#[inline]
pub(super) fn parse_plain_row(
    bytes: &[u8],
    end: RowEnd,
    slots: &[Option<usize>],
    width: usize,
    values: &mut [f64],
) -> Option<(f64, usize)> {
    let mut rest = bytes;
    let mut time = 0.0;
    let mut field = 0;
    loop {
        let slot = slots.get(field).copied().flatten();
        if field == 0 || slot.is_some() {
            let (v, used): (f64, usize) = fast_float2::parse_partial(rest).ok()?;
            if !v.is_finite() {
                return None;
            }
            match slot {
                Some(slot) if field > 0 => *values.get_mut(slot)? = v,
                _ => time = v,
            }
            rest = rest.get(used..)?;
        } else {
            let skip = rest
                .iter()
                .position(|&b| b == b',' || (end == RowEnd::LineBreak && b == b'\n'))
                .unwrap_or(rest.len());
            rest = rest.get(skip..)?;
        }
        field += 1;
        match (rest.split_first(), end) {
            (None, RowEnd::SliceEnd) => break,
            (None, RowEnd::LineBreak) => return None,
            (Some((b',', tail)), _) => rest = tail,
            (Some((b'\n', _)), RowEnd::LineBreak) => {
                rest = rest.get(1..)?;
                break;
            }
            (Some((b'\r', tail)), RowEnd::LineBreak) if tail.first() == Some(&b'\n') => {
                rest = rest.get(2..)?;
                break;
            }
            (Some(_), _) => return None,
        }
    }
    (field == width).then_some((time, bytes.len() - rest.len()))
}

pub(super) fn parse_json_row(
    line: &[u8],
    path: &str,
    line_no: u64,
    names: &[String],
    values: &mut [f64],
) -> Result<f64, MonitorError> {
    let object: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(line).map_err(|source| BadJsonLine {
            path: path.to_owned(),
            line: line_no,
            source,
        })?;
    let number = |key: &str| -> Result<f64, MonitorError> {
        let value = object.get(key).ok_or_else(|| MissingColumn {
            path: path.to_owned(),
            name: key.to_owned(),
            help: format!(
                "give `\"{key}\"` on every line; line {line_no} has {}",
                object
                    .keys()
                    .map(|k| format!("`{}`", crate::diag::printable(k)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })?;
        value.as_f64().filter(|v| v.is_finite()).ok_or_else(|| {
            BadValue {
                path: path.to_owned(),
                line: line_no,
                column: key.to_owned(),
                text: value.to_string(),
            }
            .into()
        })
    };
    for (out, name) in values.iter_mut().zip(names) {
        *out = number(name)?;
    }
    number("time")
}

/// The cells of a CSV line, trimmed of surrounding spaces and of one pair of double quotes.
/// Commas inside quotes do not split (a quoted text column may contain them).
pub(super) fn split_cells(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    let quoted = line.contains(&b'"');
    let mut rest = Some(line);
    std::iter::from_fn(move || {
        let current = rest?;
        let end = if quoted {
            let mut inside = false;
            current.iter().position(|&b| {
                if b == b'"' {
                    inside = !inside;
                }
                b == b',' && !inside
            })
        } else {
            current.iter().position(|&b| b == b',')
        };
        let (cell, next) = match end {
            Some(end) => (
                current.get(..end).unwrap_or_default(),
                current.get(end + 1..),
            ),
            None => (current, None),
        };
        rest = next;
        Some(unquote(cell.trim_ascii()))
    })
}

pub(super) fn unquote(cell: &[u8]) -> &[u8] {
    match cell {
        [b'"', inner @ .., b'"'] => inner,
        _ => cell,
    }
}

/// A finite number from a cell: `41.5`, `-2e-3`, `+1`; `NaN`, `inf` and overflowing
/// literals (`1e999`) are not. `fast-float2` parses the bytes in place, without the UTF-8
/// check `str::parse` needs (see `docs/monitoring.md` for the measured choice).
#[inline]
pub(super) fn parse_finite(cell: &[u8]) -> Option<f64> {
    fast_float2::parse::<f64, _>(cell)
        .ok()
        .filter(|v| v.is_finite())
}
