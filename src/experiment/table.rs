//! Feasibility tables: sweep cells → the paper's Table 2 layout, side by side with the paper.
//!
//! [`PAPER_TABLE2`] is the paper's published Table 2, kept ONLY as the reference printed beside
//! our results and counted against them; nothing computes with it.

use std::fmt::Write as _;

use serde::Serialize;

/// Rows (x0, degC) of the paper's Table 2.
pub const PAPER_X0: [f64; 7] = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0];
/// Columns (`t_start`, s) of the paper's Table 2.
pub const PAPER_T_START: [f64; 6] = [240.0, 300.0, 360.0, 420.0, 480.0, 540.0];
/// The paper's Table 2 as published (1 = feasible), rows [`PAPER_X0`], columns [`PAPER_T_START`].
pub const PAPER_TABLE2: [[u8; 6]; 7] = [
    [0, 0, 0, 0, 0, 1],
    [0, 0, 0, 0, 1, 1],
    [0, 0, 0, 1, 1, 1],
    [0, 0, 1, 1, 1, 1],
    [0, 1, 1, 1, 1, 1],
    [1, 1, 1, 1, 1, 1],
    [1, 1, 1, 1, 1, 1],
];

/// Tolerance for matching a grid value to a paper row or column (values are whole degC / s).
const GRID_MATCH_TOL: f64 = 1e-9;

/// The paper's entry for (x0, t_start), if that cell is in its table.
pub fn paper_cell(x0: f64, t_start_s: f64) -> Option<bool> {
    let r = PAPER_X0
        .iter()
        .position(|v| (v - x0).abs() < GRID_MATCH_TOL)?;
    let c = PAPER_T_START
        .iter()
        .position(|v| (v - t_start_s).abs() < GRID_MATCH_TOL)?;
    PAPER_TABLE2
        .get(r)
        .and_then(|row| row.get(c))
        .map(|&v| v == 1)
}

/// One cell of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepCell {
    /// Initial temperature of every component.
    pub x0: f64,
    /// Value of the swept parameter (e.g. `t_start`, seconds).
    pub param: f64,
    /// The MILP of step 0 is feasible.
    pub k0_feasible: bool,
    /// Every closed-loop step was feasible.
    pub loop_feasible: bool,
    /// The plant trace satisfies every spec (monitor).
    pub plant_satisfied: bool,
    /// Wall time of the cell, seconds.
    pub time_s: f64,
}

/// Which column of a cell a table shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Criterion {
    /// (a) step 0 feasible.
    K0Feasible,
    /// (b) every step feasible.
    LoopFeasible,
    /// (c) the plant satisfies every spec.
    PlantSatisfied,
}

impl Criterion {
    /// The cell's value for this criterion.
    pub fn of(self, c: &SweepCell) -> bool {
        match self {
            Criterion::K0Feasible => c.k0_feasible,
            Criterion::LoopFeasible => c.loop_feasible,
            Criterion::PlantSatisfied => c.plant_satisfied,
        }
    }

    /// Column name in `table2.csv`.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::K0Feasible => "k0_feasible",
            Criterion::LoopFeasible => "loop_feasible",
            Criterion::PlantSatisfied => "plant_satisfied",
        }
    }
}

/// Counts cells where `criterion` agrees with the paper, over cells the paper has.
pub fn agreement(cells: &[SweepCell], criterion: Criterion) -> (usize, usize) {
    cells
        .iter()
        .filter_map(|c| paper_cell(c.x0, c.param).map(|p| p == criterion.of(c)))
        .fold((0, 0), |(agree, total), a| {
            (agree + usize::from(a), total + 1)
        })
}

fn distinct(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v.dedup_by(|a, b| (*a - *b).abs() < GRID_MATCH_TOL);
    v
}

/// Renders ours (for `criterion`) beside the paper's, rows x0 and columns the parameter.
pub fn render_side_by_side(
    cells: &[SweepCell],
    criterion: Criterion,
    param_name: &str,
    title: &str,
) -> String {
    let rows = distinct(cells.iter().map(|c| c.x0));
    let cols = distinct(cells.iter().map(|c| c.param));
    let find = |x0: f64, p: f64| {
        cells
            .iter()
            .find(|c| (c.x0 - x0).abs() < GRID_MATCH_TOL && (c.param - p).abs() < GRID_MATCH_TOL)
    };
    let mut s = String::new();
    let _ = writeln!(s, "{title}: {} (ours) | paper Table 2", criterion.name());
    let mut header = format!("{:>6} |", format!("x0\\{param_name}"));
    for c in &cols {
        let _ = write!(header, "{c:>5}");
    }
    header.push_str("  |");
    for c in &cols {
        let _ = write!(header, "{c:>5}");
    }
    let _ = writeln!(s, "{header}");
    for &r in &rows {
        let mut line = format!("{r:>6} |");
        for &c in &cols {
            let v = find(r, c).map(|cell| criterion.of(cell));
            let mark = match (v, paper_cell(r, c)) {
                (Some(ours), Some(paper)) if ours != paper => {
                    format!("{}*", u8::from(ours))
                }
                (Some(ours), _) => format!("{} ", u8::from(ours)),
                (None, _) => "- ".to_owned(),
            };
            let _ = write!(line, "{mark:>5}");
        }
        line.push_str("  |");
        for &c in &cols {
            let p = paper_cell(r, c).map_or("-".to_owned(), |p| u8::from(p).to_string());
            let _ = write!(line, "{p:>5}");
        }
        let _ = writeln!(s, "{line}");
    }
    let (agree, total) = agreement(cells, criterion);
    let _ = writeln!(
        s,
        "agreement with the paper: {agree}/{total} cells (* marks a disagreement)"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_cells() {
        assert_eq!(paper_cell(15.0, 420.0), Some(true));
        assert_eq!(paper_cell(15.0, 360.0), Some(false));
        assert_eq!(paper_cell(5.0, 540.0), Some(true));
        assert_eq!(paper_cell(40.0, 540.0), None);
    }
}
