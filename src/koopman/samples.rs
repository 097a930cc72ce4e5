//! [`SampleRows`]: one signal group (states, inputs or disturbances) of many samples, every
//! sample the same number of values, held in one flat vector.
//!
//! A fit's data are up to 10^6 transitions of a handful of signals each. A vector per sample
//! cost an allocation per row while reading a log and a free per row afterwards, which at
//! 10^5 transitions was a quarter of a cubic-monomial fit (docs/koopman.md, "Large data"); one
//! vector per group costs neither, and its rows are contiguous for the lifting.
//!
//! The values are owned or borrowed ([`SampleRows::borrowed`]): a fit from arrays already in
//! memory (Python's `stlc.fit` on NumPy arrays) reads them where they are. Copying 10^5
//! transitions out of NumPy was an eighth of that call (perf, docs/koopman.md).

use std::borrow::Cow;

/// Rows of `width` values each, stored row after row, owned or borrowed for `'a`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SampleRows<'a> {
    values: Cow<'a, [f64]>,
    width: usize,
    /// Kept apart from `values.len() / width` so that rows of no values (no disturbances)
    /// are still counted.
    rows: usize,
}

impl<'a> SampleRows<'a> {
    /// No rows, each of `width` values.
    pub fn with_width(width: usize) -> SampleRows<'a> {
        SampleRows {
            values: Cow::Owned(Vec::new()),
            width,
            rows: 0,
        }
    }

    /// `rows` rows of `width` values each, from `values` row after row (taken, not copied),
    /// or `None` unless it holds exactly `rows * width` values.
    pub fn from_values(values: Vec<f64>, width: usize, rows: usize) -> Option<SampleRows<'a>> {
        (rows.checked_mul(width) == Some(values.len())).then_some(SampleRows {
            values: Cow::Owned(values),
            width,
            rows,
        })
    }

    /// [`SampleRows::from_values`] reading `values` where they are (nothing is copied until a
    /// row is changed or appended).
    pub fn borrowed(values: &'a [f64], width: usize, rows: usize) -> Option<SampleRows<'a>> {
        (rows.checked_mul(width) == Some(values.len())).then_some(SampleRows {
            values: Cow::Borrowed(values),
            width,
            rows,
        })
    }

    /// `rows` rows of no values (a signal group with no signals, such as a plant's
    /// disturbances that the data do not record).
    pub fn without_values(rows: usize) -> SampleRows<'a> {
        SampleRows {
            values: Cow::Owned(Vec::new()),
            width: 0,
            rows,
        }
    }

    /// All values, row after row.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Values per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// True if there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Row `k`, if there is one.
    pub fn get(&self, k: usize) -> Option<&[f64]> {
        let w = self.width;
        if k < self.rows {
            self.values.get(k * w..(k + 1) * w)
        } else {
            None
        }
    }

    /// The values of the consecutive rows `rows`, row after row, if they are all there.
    pub fn block(&self, rows: std::ops::Range<usize>) -> Option<&[f64]> {
        let w = self.width;
        if rows.end <= self.rows && rows.start <= rows.end {
            self.values.get(rows.start * w..rows.end * w)
        } else {
            None
        }
    }

    /// The rows `ks` as columns: value `j` of row `ks[r]` into `out[j * height + r]`, for
    /// `height >= ks.len()`; rows past the end leave their slots as they are. Consecutive rows
    /// (a chunk of a log) are read as one slice, without a lookup a row: the lifting of a fit
    /// reads every transition's states and inputs this way.
    pub fn columns_into(&self, ks: &[usize], height: usize, out: &mut [f64]) {
        let w = self.width;
        let block = match (ks.first(), ks.last()) {
            (Some(&first), Some(&last)) if consecutive(ks) => self.block(first..last + 1),
            _ => None,
        };
        match block {
            Some(block) => match w {
                // No signals (a plant without disturbances): no columns.
                0 => {}
                // One value a row (an input): the block is the column.
                1 => {
                    if let Some(column) = out.chunks_exact_mut(height.max(1)).next() {
                        let n = column.len().min(block.len());
                        if let (Some(to), Some(from)) = (column.get_mut(..n), block.get(..n)) {
                            to.copy_from_slice(from);
                        }
                    }
                }
                _ => {
                    // Column after column, each read with the rows' stride from the block (a
                    // few kB, in the core's cache): the inner loop has no index to compute or
                    // check, where a write a value to `j * height + r` had both.
                    let columns = out.chunks_exact_mut(height.max(1)).take(w);
                    for (j, column) in columns.enumerate() {
                        for (slot, row) in column.iter_mut().zip(block.chunks_exact(w)) {
                            if let Some(&v) = row.get(j) {
                                *slot = v;
                            }
                        }
                    }
                }
            },
            None => {
                let columns = out.chunks_exact_mut(height.max(1)).take(w);
                for (j, column) in columns.enumerate() {
                    for (slot, &k) in column.iter_mut().zip(ks) {
                        if let Some(&v) = self.get(k).and_then(|row| row.get(j)) {
                            *slot = v;
                        }
                    }
                }
            }
        }
    }

    /// The rows in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &[f64]> + DoubleEndedIterator + '_ {
        (0..self.rows).map(|k| self.get(k).unwrap_or_default())
    }

    /// The rows in order, to change in place.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut [f64]> + '_ {
        let (width, rows) = (self.width, self.rows);
        // `chunks_exact_mut(0)` is not defined: rows of no values are yielded on their own.
        let empty = if width == 0 { rows } else { 0 };
        self.values
            .to_mut()
            .chunks_exact_mut(width.max(1))
            .chain(std::iter::repeat_with(<&mut [f64]>::default).take(empty))
    }

    /// The rows as vectors (a copy).
    pub fn to_rows(&self) -> Vec<Vec<f64>> {
        self.iter().map(<[f64]>::to_vec).collect()
    }

    /// Appends `row`; returns false, and appends nothing, unless it has `width` values.
    #[must_use]
    pub fn push(&mut self, row: &[f64]) -> bool {
        if row.len() != self.width {
            return false;
        }
        self.values.to_mut().extend_from_slice(row);
        self.rows += 1;
        true
    }

    /// Room for `additional` more rows without reallocating.
    pub fn reserve(&mut self, additional: usize) {
        self.values.to_mut().reserve(additional * self.width);
    }
}

/// Whether every entry of `ks` is the one before plus one (rows read as one block). Without
/// an early exit, as one sum of differences (a loop the compiler vectorises): every chunk of
/// a fit asks it several times, and a comparison a row was a tenth of its transposition
/// (perf, docs/koopman.md).
pub(crate) fn consecutive(ks: &[usize]) -> bool {
    let Some(&first) = ks.first() else {
        return true;
    };
    ks.iter()
        .zip(first..)
        .fold(0, |differ, (&k, expected)| differ | (k ^ expected))
        == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_of_the_wrong_width_are_refused_and_empty_rows_are_counted() {
        let mut rows = SampleRows::with_width(2);
        assert!(rows.push(&[1.0, 2.0]));
        assert!(!rows.push(&[3.0]));
        assert!(rows.push(&[4.0, 5.0]));
        assert_eq!(rows.len(), 2);
        assert_eq!(rows.get(1), Some(&[4.0, 5.0][..]));
        assert_eq!(rows.get(2), None);
        assert_eq!(
            rows.iter().collect::<Vec<_>>(),
            [&[1.0, 2.0][..], &[4.0, 5.0]]
        );

        assert_eq!(
            SampleRows::without_values(2),
            SampleRows::from_values(Vec::new(), 0, 2).unwrap()
        );
        let mut none = SampleRows::with_width(0);
        assert!(none.push(&[]));
        assert!(none.push(&[]));
        assert_eq!((none.len(), none.get(1)), (2, Some(&[][..])));
        assert_eq!(none.iter_mut().count(), 2);
        for row in rows.iter_mut() {
            row[0] = -row[0];
        }
        assert_eq!(rows.to_rows(), [vec![-1.0, 2.0], vec![-4.0, 5.0]]);
    }

    #[test]
    fn borrowed_rows_read_as_owned_ones_and_are_copied_before_a_change() {
        let values = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(SampleRows::borrowed(&values, 4, 2), None);
        let owned = SampleRows::from_values(values.to_vec(), 2, 3).unwrap();
        let mut borrowed = SampleRows::borrowed(&values, 2, 3).unwrap();
        assert_eq!(borrowed, owned);
        assert_eq!(borrowed.values(), &values[..]);
        assert!(borrowed.push(&[7.0, 8.0]));
        for row in borrowed.iter_mut() {
            row[1] = 0.0;
        }
        assert_eq!(borrowed.to_rows()[3], [7.0, 0.0]);
        // The borrowed values are untouched.
        assert_eq!(values, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn rows_are_read_as_columns_consecutive_or_not() {
        let mut rows = SampleRows::with_width(2);
        for k in 0..4 {
            assert!(rows.push(&[k as f64, 10.0 + k as f64]));
        }
        let mut out = vec![-1.0; 6];
        rows.columns_into(&[1, 2, 3], 3, &mut out);
        assert_eq!(out, [1.0, 2.0, 3.0, 11.0, 12.0, 13.0]);
        rows.columns_into(&[0, 3], 3, &mut out);
        assert_eq!(out, [0.0, 3.0, 3.0, 10.0, 13.0, 13.0]);
        // A row past the end leaves its slots.
        rows.columns_into(&[3, 4], 3, &mut out);
        assert_eq!(out, [3.0, 3.0, 3.0, 13.0, 13.0, 13.0]);
        // Rows out of order or repeated are read one by one, not as the span they cover.
        rows.columns_into(&[2, 2, 3], 3, &mut out);
        assert_eq!(out, [2.0, 2.0, 3.0, 12.0, 12.0, 13.0]);
        rows.columns_into(&[3, 1, 2], 3, &mut out);
        assert_eq!(out, [3.0, 1.0, 2.0, 13.0, 11.0, 12.0]);
    }
}
