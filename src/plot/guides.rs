//! What a figure shows besides the traces, from the spec: the [`FigureContext`] of a loop, the
//! [`Guide`] lines of the spec's bands, and drawing them.

use plotters::prelude::*;

use super::render::{DrawError, TimeChart, swatch};
use crate::hir::bands::{Band, Limit, Quantifier, bands_on};
use crate::hir::{self, Bound};

/// What the figures show besides the traces, taken from the spec and the plant: the bands the
/// spec's requirements put on the plotted signals (over the windows where they apply), the
/// signals' names and units, the plant's name, and the cost's reference.
#[derive(Clone, Debug)]
pub struct FigureContext {
    /// The plotted output: its name and unit (from the spec).
    pub output: SignalLabel,
    /// The plotted input.
    pub input: SignalLabel,
    /// The bands on the output, from [`crate::hir::bands::bands_on`].
    pub output_bands: Vec<Band>,
    /// The bands on the input.
    pub input_bands: Vec<Band>,
    /// The spec's sampling period, seconds (band windows are in samples).
    pub period_s: f64,
    /// The cost's output reference, drawn as such (not as a spec threshold).
    pub reference: Option<f64>,
    /// The plant's name, for titles.
    pub plant: String,
    /// Labels of the plant's states (Fig. 2's legend).
    pub state_labels: Vec<String>,
    /// The unit of the plant's states when they share one (Fig. 2's axis), else empty.
    pub state_unit: String,
}

/// A plotted signal's name and unit.
#[derive(Clone, Debug)]
pub struct SignalLabel {
    /// The spec's name, e.g. `y`.
    pub name: String,
    /// The declared unit, e.g. `degC` (empty when the spec declares none).
    pub unit: String,
}

impl SignalLabel {
    pub(crate) fn axis(&self) -> String {
        if self.unit.is_empty() {
            self.name.clone()
        } else {
            format!("{} [{}]", self.name, self.unit)
        }
    }
}

impl FigureContext {
    /// The context of a spec's first output and first input (the experiment's SISO loop).
    pub fn from_spec(
        spec: &hir::Spec,
        plant: &str,
        reference: Option<f64>,
        state_labels: Vec<String>,
        state_unit: &str,
    ) -> Option<FigureContext> {
        let find = |role: hir::Role| {
            spec.signals
                .iter()
                .position(|s| s.role == role)
                .and_then(|i| u32::try_from(i).ok())
                .map(hir::SignalId)
        };
        let (y, u) = (find(hir::Role::Output)?, find(hir::Role::Input)?);
        let label = |id| {
            let sig = spec.signal(id);
            SignalLabel {
                name: sig.name.clone(),
                unit: sig.unit.clone().unwrap_or_default(),
            }
        };
        Some(FigureContext {
            output: label(y),
            input: label(u),
            output_bands: bands_on(spec, y),
            input_bands: bands_on(spec, u),
            period_s: spec.period_s,
            reference,
            plant: plant.to_owned(),
            state_labels,
            state_unit: state_unit.to_owned(),
        })
    }
}

/// A horizontal line a figure draws for a spec bound: where, when, and what it says.
#[derive(Clone, Debug, PartialEq)]
pub struct Guide {
    /// The bound, in the signal's unit.
    pub value: f64,
    /// First time it applies, seconds.
    pub from_s: f64,
    /// Last time it applies, seconds (the figure's end for `end`).
    pub to_s: f64,
    /// The legend text, e.g. `phi1: y >= 40 degC from 420 s`.
    pub label: String,
    /// Whether this is a lower bound (the margin panel measures above it).
    pub lower: bool,
}

/// The guide lines of `bands` on `signal`, clipped to `[0, t_end]`. Both limits of a band get
/// a line; the first line of a band carries its legend text.
pub fn guides(bands: &[Band], signal: &SignalLabel, period_s: f64, t_end: f64) -> Vec<Guide> {
    let mut out = Vec::new();
    for band in bands {
        let from_s = f64::from(band.window.from) * period_s;
        let to_s = match band.window.to {
            Bound::Samples(k) => (f64::from(k) * period_s).min(t_end),
            Bound::End => t_end,
        };
        if from_s > t_end {
            continue;
        }
        let unit = if signal.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", signal.unit)
        };
        let op = |l: &Limit, lower: bool| match (lower, l.inclusive) {
            (true, true) => ">=",
            (true, false) => ">",
            (false, true) => "<=",
            (false, false) => "<",
        };
        let condition = match (&band.lo, &band.hi) {
            (Some(lo), Some(hi)) => format!(
                "{} {} {} {} {}{unit}",
                num(lo.value),
                if lo.inclusive { "<=" } else { "<" },
                signal.name,
                if hi.inclusive { "<=" } else { "<" },
                num(hi.value)
            ),
            (Some(lo), None) => format!("{} {} {}{unit}", signal.name, op(lo, true), num(lo.value)),
            (None, Some(hi)) => {
                format!("{} {} {}{unit}", signal.name, op(hi, false), num(hi.value))
            }
            (None, None) => continue,
        };
        let mut label = format!("{}: {condition}", band.requirement);
        if band.alternative {
            label.push_str(" (one of)");
        }
        if band.quantifier == Quantifier::Some {
            label.push_str(" (at some sample)");
        }
        if from_s > 0.0 {
            label.push_str(&format!(" from {} s", num(from_s)));
        }
        let mut first = true;
        for (limit, lower) in [(&band.lo, true), (&band.hi, false)] {
            if let Some(l) = limit {
                out.push(Guide {
                    value: l.value,
                    from_s,
                    to_s,
                    label: if first { label.clone() } else { String::new() },
                    lower,
                });
                first = false;
            }
        }
    }
    out
}

/// A number as a label shows it: no trailing zeros.
pub(crate) fn num(v: f64) -> String {
    format!("{v}")
}

/// Colour of the spec's bounds.
pub(crate) const GUIDE_COLOR: RGBColor = RGBColor(200, 30, 30);
/// Colour of the cost reference.
pub(crate) const REFERENCE_COLOR: RGBColor = RGBColor(120, 120, 120);

/// Draws the guides as dashed lines over their windows, each labelled band once.
pub(crate) fn draw_guides<'a, DB: DrawingBackend + 'a>(
    chart: &mut TimeChart<'a, DB>,
    guides: &[Guide],
) -> Result<(), DrawError> {
    let style = GUIDE_COLOR.stroke_width(1);
    for g in guides {
        let series = chart.draw_series(DashedLineSeries::new(
            vec![(g.from_s, g.value), (g.to_s, g.value)],
            6,
            4,
            style,
        ))?;
        if !g.label.is_empty() {
            series.label(g.label.clone()).legend(swatch(style));
        }
    }
    Ok(())
}
