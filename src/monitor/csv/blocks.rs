//! The offline reader's fast path: a CSV trace held in memory (a mapped file) parsed on every
//! core, straight into the trace's columns.
//!
//! Parsing the numbers is almost all of the time `stlc monitor` spends on a large trace
//! (docs/monitoring.md). The bytes are cut at line breaks into pieces, a few per core so that
//! the cores finish together. The lines of every piece are counted first (a vectorised pass
//! over the bytes), the columns are allocated once with a row per line, and each piece parses
//! its rows into its own stretch of them: no row is copied, and the columns' pages are first
//! touched by the cores that fill them. Only where blank lines left a piece with fewer rows
//! than lines are the rows after it moved down. The time grid, which depends on the row
//! before, is checked afterwards (`TraceReader::rest_in_parallel`).
//!
//! The pieces parse rows exactly as the streaming [`TraceReader`](super::TraceReader) does:
//! the in-place path for the common row, the general line path for anything else. A line the
//! pieces cannot read is read again by the caller with its line number, for the error.

use rayon::prelude::*;

use super::{Columns, MAX_LINE_BYTES, RowEnd, parse_csv_row, parse_plain_row};

/// Smallest piece worth a task of its own: a quarter of a megabyte parses in about a
/// millisecond, against microseconds to hand a task to another core.
const MIN_PIECE_BYTES: usize = 256 * 1024;

/// Pieces per worker thread: more than one, so that a core that finishes early (its piece had
/// shorter numbers, or the other core was taken by another process) takes another piece.
const PIECES_PER_WORKER: usize = 4;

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
        line_of(&self.shifts, r)
    }
}

/// The line offset of row `r`, by `shifts` as in [`Rows::shifts`].
fn line_of(shifts: &[(usize, u64)], r: usize) -> u64 {
    let at = shifts.partition_point(|&(row, _)| row <= r);
    let shift = at
        .checked_sub(1)
        .and_then(|i| shifts.get(i))
        .map_or(0, |&(_, s)| s);
    r as u64 + shift
}

/// The first line that is not a row: its offset from the first line read, and its bytes.
#[derive(Debug)]
pub(super) struct BadLine {
    pub offset: u64,
    pub text: Vec<u8>,
}

/// One piece's stretch of the columns: a row per line of the piece.
struct Stretch<'a> {
    times: &'a mut [f64],
    columns: Vec<&'a mut [f64]>,
}

/// What a piece read into its stretch.
#[derive(Debug)]
struct Piece {
    /// Rows written, from the start of the stretch.
    rows: usize,
    /// The lines read (all of the piece's, if it has no bad line).
    lines: u64,
    /// As [`Rows::shifts`], from the piece's first row and line.
    shifts: Vec<(usize, u64)>,
    /// The offset within the piece and the text of the first line that is not a row.
    bad: Option<(u64, Vec<u8>)>,
}

/// Reads every line of `bytes` (the trace after its header) into rows: all of them, or those
/// before the first line that is not a row, and that line.
pub(super) fn read_rows(bytes: &[u8], columns: &Columns) -> (Rows, Option<BadLine>) {
    let workers = rayon::current_num_threads().max(1);
    let parts = (bytes.len() / MIN_PIECE_BYTES).clamp(1, workers * PIECES_PER_WORKER);
    read_rows_in(bytes, columns, parts)
}

/// [`read_rows`] in at most `parts` pieces.
fn read_rows_in(bytes: &[u8], columns: &Columns, parts: usize) -> (Rows, Option<BadLine>) {
    let pieces = split_at_lines(bytes, parts);
    let lines: Vec<usize> = pieces.par_iter().map(|p| count_lines(p)).collect();
    let total: usize = lines.iter().sum();
    // `vec!` of zeros takes pages the kernel maps on first write: by the core parsing there.
    let mut times = vec![0.0; total];
    let mut values: Vec<Vec<f64>> = (0..columns.names.len()).map(|_| vec![0.0; total]).collect();
    let stretches = stretches(&mut times, &mut values, &lines);
    let read: Vec<Piece> = pieces
        .into_par_iter()
        .zip(stretches)
        .map(|(piece, stretch)| parse_piece(piece, columns, stretch))
        .collect();

    let mut rows = Rows {
        times,
        columns: values,
        shifts: Vec::new(),
    };
    let (mut kept, mut start, mut lines_before) = (0, 0, 0);
    let mut bad = None;
    for (piece, &piece_lines) in read.into_iter().zip(&lines) {
        if start != kept {
            let moved = start..start + piece.rows;
            for column in std::iter::once(&mut rows.times).chain(&mut rows.columns) {
                column.copy_within(moved.clone(), kept);
            }
        }
        append_shifts(&mut rows.shifts, &piece.shifts, kept, lines_before);
        kept += piece.rows;
        if let Some((offset, text)) = piece.bad {
            bad = Some(BadLine {
                offset: lines_before + offset,
                text,
            });
            break;
        }
        lines_before += piece.lines;
        start += piece_lines;
    }
    for column in std::iter::once(&mut rows.times).chain(&mut rows.columns) {
        column.truncate(kept);
    }
    (rows, bad)
}

/// Lines in `bytes`: its line breaks, and a last line without one.
fn count_lines(bytes: &[u8]) -> usize {
    // memchr's count is vectorised for the CPU it runs on (AVX2 where there is one).
    let breaks = memchr::memchr_iter(b'\n', bytes).count();
    breaks + usize::from(bytes.last().is_some_and(|&b| b != b'\n'))
}

/// The columns cut into consecutive stretches of `lines[i]` rows, one per piece.
fn stretches<'a>(
    times: &'a mut [f64],
    columns: &'a mut [Vec<f64>],
    lines: &[usize],
) -> Vec<Stretch<'a>> {
    let mut times_rest = times;
    let mut column_rests: Vec<&mut [f64]> = columns.iter_mut().map(Vec::as_mut_slice).collect();
    let mut out = Vec::with_capacity(lines.len());
    for &n in lines {
        // The lengths sum to the columns' length: every split is in range.
        let (head, tail) = std::mem::take(&mut times_rest)
            .split_at_mut_checked(n)
            .unwrap_or_default();
        times_rest = tail;
        let mut heads = Vec::with_capacity(column_rests.len());
        for rest in &mut column_rests {
            let (head, tail) = std::mem::take(rest)
                .split_at_mut_checked(n)
                .unwrap_or_default();
            *rest = tail;
            heads.push(head);
        }
        out.push(Stretch {
            times: head,
            columns: heads,
        });
    }
    out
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

/// Appends to `shifts` those of a piece (`piece`, from its own first row and line) whose rows
/// start at global row `first_row`, with its first line `lines_before` lines after the first
/// line read.
fn append_shifts(
    shifts: &mut Vec<(usize, u64)>,
    piece: &[(usize, u64)],
    first_row: usize,
    lines_before: u64,
) {
    // Global row `first_row + r` is on line `lines_before + r + shift`, for the piece's `shift`
    // of `r`; every earlier row took a line, so `lines_before >= first_row`.
    let base = lines_before.saturating_sub(first_row as u64);
    let mut current = shifts.last().map_or(0, |&(_, s)| s);
    let starts = std::iter::once((0, line_of(piece, 0))).chain(piece.iter().copied());
    for (r, shift) in starts {
        if base + shift != current {
            current = base + shift;
            shifts.push((first_row + r, current));
        }
    }
}

/// The rows of whole lines into `out`, up to the first line that is not a row.
fn parse_piece(bytes: &[u8], columns: &Columns, mut out: Stretch<'_>) -> Piece {
    let mut values = vec![0.0; columns.names.len()];
    let mut piece = Piece {
        rows: 0,
        lines: 0,
        shifts: Vec::new(),
        bad: None,
    };
    let mut rest = bytes;
    let mut shift: u64 = 0;
    while !rest.is_empty() {
        let line = piece.lines;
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
                    piece.bad = Some((line, text.to_vec()));
                    return piece;
                }
                if text.iter().all(u8::is_ascii_whitespace) {
                    piece.lines += 1;
                    continue;
                }
                match parse_csv_row(text, "", line, columns, &mut values) {
                    Ok(time) => time,
                    Err(_) => {
                        piece.bad = Some((line, text.to_vec()));
                        return piece;
                    }
                }
            }
        };
        let row = piece.rows;
        // The stretch has a row per line, and every row took a line: always in range.
        let Some(slot) = out.times.get_mut(row) else {
            piece.bad = Some((line, Vec::new()));
            return piece;
        };
        *slot = time;
        for (column, &v) in out.columns.iter_mut().zip(&values) {
            if let Some(slot) = column.get_mut(row) {
                *slot = v;
            }
        }
        if line - row as u64 != shift {
            shift = line - row as u64;
            piece.shifts.push((row, shift));
        }
        piece.rows += 1;
        piece.lines += 1;
    }
    piece
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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
        let (rows, bad) = read_rows(b"0,1\n\n1,2\n \n\n2,3\n", &columns(&slots, &names));
        assert!(bad.is_none());
        assert_eq!(rows.times, vec![0.0, 1.0, 2.0]);
        let lines: Vec<u64> = (0..3).map(|r| rows.line_of(r)).collect();
        assert_eq!(lines, vec![0, 2, 5]);
    }

    #[test]
    fn rows_from_any_number_of_pieces_keep_their_order_and_lines() {
        let slots = [None, Some(0)];
        let names = ["x".to_owned()];
        let text = b"0,1\n\n1,2\n2,3\n\n\n3,4\n4,5\n5,6";
        for parts in 1..=9 {
            let (rows, bad) = read_rows_in(text, &columns(&slots, &names), parts);
            assert!(bad.is_none(), "{parts} parts");
            let lines: Vec<u64> = (0..6).map(|r| rows.line_of(r)).collect();
            assert_eq!(lines, vec![0, 2, 3, 6, 7, 8], "{parts} parts");
            assert_eq!(
                rows.times,
                vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0],
                "{parts} parts"
            );
            assert_eq!(
                rows.columns[0],
                vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                "{parts} parts"
            );
        }
    }

    #[test]
    fn a_bad_line_is_reported_by_its_offset_from_any_piece() {
        let slots = [None, Some(0)];
        let names = ["x".to_owned()];
        let mut text = Vec::new();
        for k in 0..300_000 {
            text.extend_from_slice(format!("{k},{}\n", k % 7).as_bytes());
        }
        text.extend_from_slice(b"300000,oops\n300001,2\n");
        for parts in [1, 2, 8] {
            let (rows, bad) = read_rows_in(&text, &columns(&slots, &names), parts);
            let bad = bad.unwrap_or_else(|| panic!("{parts} parts: no bad line"));
            assert_eq!(bad.offset, 300_000);
            assert_eq!(bad.text, b"300000,oops".to_vec());
            assert_eq!(rows.times.len(), 300_000, "the rows before it are kept");
        }
    }

    /// One line over `time,x,note,y`: plain rows, blank lines, spaces, quotes, CRLF, a bad
    /// cell, a short row.
    fn line(k: usize) -> impl Strategy<Value = String> {
        prop_oneof![
            8 => (-1e3..1e3f64, -1e3..1e3f64).prop_map(move |(x, y)| format!("{k},{x},a,{y}\n")),
            1 => Just("\n".to_owned()),
            1 => Just("  \r\n".to_owned()),
            1 => (-1e3..1e3f64).prop_map(move |x| format!(" {k} , \"{x}\" ,\"b,c\", 2\r\n")),
            1 => Just(format!("{k},oops,a,1\n")),
            1 => Just(format!("{k},1,a\n")),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        #[test]
        fn any_number_of_pieces_reads_what_one_piece_reads(
            lines in (1usize..80).prop_flat_map(|n| (0..n).map(line).collect::<Vec<_>>()),
            final_break in any::<bool>(),
            parts in 2usize..12,
        ) {
            let slots = [None, Some(0), None, Some(1)];
            let names = ["x".to_owned(), "y".to_owned()];
            let columns = columns(&slots, &names);
            let mut text = lines.concat();
            if !final_break && text.ends_with('\n') {
                text.pop();
            }
            let summary = |(rows, bad): (Rows, Option<BadLine>)| {
                let lines: Vec<u64> = (0..rows.times.len()).map(|r| rows.line_of(r)).collect();
                (rows.times, rows.columns, lines, bad.map(|b| (b.offset, b.text)))
            };
            let whole = summary(read_rows_in(text.as_bytes(), &columns, 1));
            let pieces = summary(read_rows_in(text.as_bytes(), &columns, parts));
            prop_assert_eq!(whole, pieces);
        }
    }
}
