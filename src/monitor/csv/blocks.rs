//! The offline reader's fast path: the rows of a CSV trace read in blocks, and each block
//! parsed in pieces on every core.
//!
//! Parsing the numbers is almost all of the time `stlc monitor` spends on a large trace
//! (docs/monitoring.md). A block of [`BLOCK_BYTES`] ends at a line break; it is cut into one
//! piece per worker thread, again at line breaks, and the pieces are parsed at the same time
//! into columns of their own, which are then appended in order, while the next block is read.
//! Only the time checks, which depend on the row before, run in sequence afterwards. Memory is
//! two blocks and the pieces' buffers (reused from block to block) besides the trace.
//!
//! The pieces parse rows exactly as the streaming [`TraceReader`](super::TraceReader) does:
//! the in-place path for the common row, the general line path for anything else. A line the
//! pieces cannot read is read again by the caller with its line number, for the error.

use std::io::Read;

use rayon::prelude::*;

use super::{Columns, MAX_LINE_BYTES, RowEnd, parse_csv_row, parse_plain_row};

/// Bytes read per block: larger than [`MAX_LINE_BYTES`], so that a block holds at least one
/// whole line of any accepted trace, and large enough that splitting it among the cores costs
/// little beside the parsing (a few microseconds against milliseconds).
const BLOCK_BYTES: usize = 4 * MAX_LINE_BYTES;

/// The rows of some consecutive lines.
#[derive(Debug, Default)]
pub(super) struct Rows {
    /// The time of every row.
    pub times: Vec<f64>,
    /// Per signal, its value in every row.
    pub columns: Vec<Vec<f64>>,
    /// The lines the rows came from, as offsets from the first line read: where row `r` is not
    /// on line `r + shift` for the `shift` of the row before (after a blank line), the pair
    /// `(r, shift)`.
    pub shifts: Vec<(usize, u64)>,
}

impl Rows {
    /// The line offset of row `r`.
    pub fn line_of(&self, r: usize) -> u64 {
        let at = self.shifts.partition_point(|&(row, _)| row <= r);
        let shift = at
            .checked_sub(1)
            .and_then(|i| self.shifts.get(i))
            .map_or(0, |&(_, s)| s);
        r as u64 + shift
    }
}

/// Where reading the rows stopped short.
#[derive(Debug)]
pub(super) enum Stop {
    /// The input could not be read.
    Read(std::io::Error),
    /// Line `offset` (from the first line read; its bytes in `text`) is too long or not a row.
    Line { offset: u64, text: Vec<u8> },
}

/// A piece's rows up to its end or to its first line that is not a row.
#[derive(Debug)]
struct Piece {
    rows: Rows,
    /// The lines read (all of the piece's, if it has no bad line).
    lines: u64,
    /// The offset within the piece and the text of the first line that is not a row.
    bad: Option<(u64, Vec<u8>)>,
}

/// Reads every remaining line of `input` (after the header) into rows: all of them, or those
/// before the line where reading stopped, and why. The next block is read while the pieces
/// of the current one are parsed.
pub(super) fn read_rows(mut input: impl Read + Send, columns: &Columns) -> (Rows, Option<Stop>) {
    let workers = rayon::current_num_threads().max(1);
    let mut rows = Rows {
        columns: vec![Vec::new(); columns.names.len()],
        ..Rows::default()
    };
    // The pieces' buffers, reused from block to block: their pages are touched once.
    let mut scratch: Vec<Rows> = (0..workers).map(|_| Rows::default()).collect();
    let mut lines_before: u64 = 0;
    let mut current = vec![0; BLOCK_BYTES];
    let mut next = vec![0; BLOCK_BYTES];
    let (mut filled, mut at_end) = match fill(&mut input, &mut current, 0) {
        Ok(read) => read,
        Err(e) => return (rows, Some(Stop::Read(e))),
    };
    loop {
        let block = current.get(..filled).unwrap_or_default();
        // The complete lines; at the end of the input, the last line needs no line break.
        let complete = if at_end {
            block.len()
        } else {
            match block.iter().rposition(|&b| b == b'\n') {
                Some(last) => last + 1,
                // A full block without a line break: the line is longer than the limit.
                None => {
                    let text = block.get(..=MAX_LINE_BYTES).unwrap_or_default().to_vec();
                    let stop = Stop::Line {
                        offset: lines_before,
                        text,
                    };
                    return (rows, Some(stop));
                }
            }
        };
        let (whole, carry) = block.split_at(complete);
        let carried = carry.len();
        if let Some(start) = next.get_mut(..carried) {
            start.copy_from_slice(carry);
        }
        let buffers = std::mem::take(&mut scratch);
        let (pieces, read) = rayon::join(
            || -> Vec<Piece> {
                split_at_lines(whole, workers)
                    .into_par_iter()
                    .zip(buffers)
                    .map(|(piece, buffer)| parse_piece(piece, columns, buffer))
                    .collect()
            },
            || (!at_end).then(|| fill(&mut input, &mut next, carried)),
        );
        for piece in pieces {
            append(&mut rows, &piece.rows, lines_before);
            if let Some((offset, text)) = piece.bad {
                let offset = lines_before + offset;
                return (rows, Some(Stop::Line { offset, text }));
            }
            lines_before += piece.lines;
            scratch.push(piece.rows);
        }
        scratch.resize_with(workers, Rows::default);
        match read {
            None => return (rows, None),
            Some(Err(e)) => return (rows, Some(Stop::Read(e))),
            Some(Ok((now_filled, now_at_end))) => {
                (filled, at_end) = (now_filled, now_at_end);
                std::mem::swap(&mut current, &mut next);
            }
        }
    }
}

/// Fills `block` after its first `filled` bytes from `input`: the bytes it now holds, and
/// whether the input ended.
fn fill(
    input: &mut impl Read,
    block: &mut [u8],
    mut filled: usize,
) -> std::io::Result<(usize, bool)> {
    while let Some(room) = block.get_mut(filled..).filter(|r| !r.is_empty()) {
        match input.read(room) {
            Ok(0) => return Ok((filled, true)),
            Ok(read) => filled += read,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok((filled, false))
}

/// Appends a piece's rows whose first line is `lines_before` lines after the first line read.
fn append(rows: &mut Rows, piece: &Rows, lines_before: u64) {
    append_shifts(&mut rows.shifts, piece, rows.times.len(), lines_before);
    rows.times.extend_from_slice(&piece.times);
    for (column, values) in rows.columns.iter_mut().zip(&piece.columns) {
        column.extend_from_slice(values);
    }
}

/// `bytes` (whole lines) cut into at most `parts` runs of whole lines of similar size.
fn split_at_lines(bytes: &[u8], parts: usize) -> Vec<&[u8]> {
    let mut out = Vec::with_capacity(parts);
    let mut rest = bytes;
    for part in (1..=parts).rev() {
        if rest.is_empty() {
            break;
        }
        let target = rest.len() / part;
        let cut = match rest
            .get(target..)
            .and_then(|t| t.iter().position(|&b| b == b'\n'))
        {
            Some(p) if part > 1 => target + p + 1,
            _ => rest.len(),
        };
        let (piece, tail) = rest.split_at(cut.min(rest.len()));
        out.push(piece);
        rest = tail;
    }
    out
}

/// Appends to `shifts` those of a piece's rows that start at global row `first_row`, with
/// its first line `lines_before` lines after the first line read.
fn append_shifts(
    shifts: &mut Vec<(usize, u64)>,
    piece: &Rows,
    first_row: usize,
    lines_before: u64,
) {
    // Global row `first_row + r` is on line `lines_before + r + shift`, for the piece's `shift`
    // of `r`; every earlier row took a line, so `lines_before >= first_row`.
    let base = lines_before.saturating_sub(first_row as u64);
    let mut current = shifts.last().map_or(0, |&(_, s)| s);
    let starts = std::iter::once((0, piece.line_of(0))).chain(piece.shifts.iter().copied());
    for (r, shift) in starts {
        if base + shift != current {
            current = base + shift;
            shifts.push((first_row + r, current));
        }
    }
}

/// The rows of whole lines, up to the first line that is not a row.
fn parse_piece(bytes: &[u8], columns: &Columns, mut rows: Rows) -> Piece {
    let signals = columns.names.len();
    rows.times.clear();
    rows.shifts.clear();
    rows.columns.resize_with(signals, Vec::new);
    rows.columns.iter_mut().for_each(Vec::clear);
    let mut values = vec![0.0; signals];
    let mut line: u64 = 0;
    let mut rest = bytes;
    let mut shift: u64 = 0;
    while !rest.is_empty() {
        let time = match parse_plain_row(
            rest,
            RowEnd::LineBreak,
            &columns.slots,
            columns.width,
            &mut values,
        ) {
            Some((time, used)) if used <= MAX_LINE_BYTES + 2 => {
                rest = rest.get(used..).unwrap_or_default();
                time
            }
            _ => {
                let end = rest.iter().position(|&b| b == b'\n');
                let mut text = rest.get(..end.unwrap_or(rest.len())).unwrap_or_default();
                rest = end.and_then(|e| rest.get(e + 1..)).unwrap_or_default();
                if let Some(stripped) = text.strip_suffix(b"\r") {
                    text = stripped;
                }
                if text.len() > MAX_LINE_BYTES {
                    return Piece {
                        rows,
                        lines: line,
                        bad: Some((line, text.to_vec())),
                    };
                }
                if text.iter().all(u8::is_ascii_whitespace) {
                    line += 1;
                    continue;
                }
                match parse_csv_row(text, "", line, columns, &mut values) {
                    Ok(time) => time,
                    Err(_) => {
                        return Piece {
                            rows,
                            lines: line,
                            bad: Some((line, text.to_vec())),
                        };
                    }
                }
            }
        };
        let row = rows.times.len();
        if line - row as u64 != shift {
            shift = line - row as u64;
            rows.shifts.push((row, shift));
        }
        rows.times.push(time);
        for (column, &v) in rows.columns.iter_mut().zip(&values) {
            column.push(v);
        }
        line += 1;
    }
    Piece {
        rows,
        lines: line,
        bad: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns(slots: &[Option<usize>], names: &[String]) -> Columns {
        Columns {
            time_name: "t".to_owned(),
            slots: slots.to_vec(),
            names: names.to_vec(),
            width: slots.len(),
        }
    }

    #[test]
    fn pieces_cut_at_line_breaks_cover_the_bytes_once() {
        let text = b"0,1\n1,2\n2,3\n3,4\n4,5\n";
        for parts in 1..=7 {
            let pieces = split_at_lines(text, parts);
            assert!(pieces.len() <= parts);
            assert_eq!(pieces.concat(), text.to_vec(), "{parts} parts");
            assert!(pieces.iter().all(|p| p.ends_with(b"\n")));
        }
    }

    #[test]
    fn blank_lines_shift_the_line_numbers_of_the_rows_after_them() {
        let slots = [None, Some(0)];
        let names = ["x".to_owned()];
        let piece = parse_piece(
            b"0,1\n\n1,2\n \n\n2,3\n",
            &columns(&slots, &names),
            Rows::default(),
        );
        assert!(piece.bad.is_none());
        assert_eq!(piece.rows.times, vec![0.0, 1.0, 2.0]);
        assert_eq!(piece.lines, 6);
        let lines: Vec<u64> = (0..3).map(|r| piece.rows.line_of(r)).collect();
        assert_eq!(lines, vec![0, 2, 5]);
    }

    #[test]
    fn rows_appended_from_pieces_keep_their_lines() {
        let slots = [None, Some(0)];
        let names = ["x".to_owned()];
        let text = b"0,1\n\n1,2\n2,3\n\n\n3,4\n4,5\n5,6\n";
        let mut rows = Rows {
            columns: vec![Vec::new()],
            ..Rows::default()
        };
        let mut before = 0;
        for piece in split_at_lines(text, 3) {
            let piece = parse_piece(piece, &columns(&slots, &names), Rows::default());
            append(&mut rows, &piece.rows, before);
            before += piece.lines;
        }
        let lines: Vec<u64> = (0..6).map(|r| rows.line_of(r)).collect();
        assert_eq!(lines, vec![0, 2, 3, 6, 7, 8]);
        assert_eq!(rows.times, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(rows.columns[0], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn a_bad_line_is_reported_by_its_offset_across_blocks() {
        let slots = [None, Some(0)];
        let names = ["x".to_owned()];
        let mut text = Vec::new();
        for k in 0..300_000 {
            text.extend_from_slice(format!("{k},{}\n", k % 7).as_bytes());
        }
        text.extend_from_slice(b"300000,oops\n");
        match read_rows(text.as_slice(), &columns(&slots, &names)) {
            (rows, Some(Stop::Line { offset, text })) => {
                assert_eq!(offset, 300_000);
                assert_eq!(text, b"300000,oops".to_vec());
                assert_eq!(rows.times.len(), 300_000, "the rows before it are kept");
            }
            (_, other) => panic!("{other:?}"),
        }
    }
}
