//! Units of measurement: the table of known unit symbols, dimensions as exponent vectors,
//! and the scale of each unit relative to its dimension's base unit.
//!
//! Values are converted to base units (s, W, J = W·s, m) while checking and back to the
//! declared unit of a signal or the unit of a comparison when the HIR is built. Absolute
//! temperatures in °C and K are distinct dimensions: converting between them needs an
//! offset, which an affine MILP predicate could carry but a user rarely means; `check`
//! reports the mix instead.

use std::borrow::Cow;
use std::fmt;

/// Exponents of the base dimensions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub(crate) struct Dim {
    /// Seconds.
    pub time: i8,
    /// Watts.
    pub power: i8,
    /// Metres.
    pub length: i8,
    /// Degrees Celsius (absolute).
    pub celsius: i8,
    /// Kelvin (absolute).
    pub kelvin: i8,
    /// Amperes.
    pub current: i8,
}

impl Dim {
    /// No dimension.
    pub const NONE: Dim = Dim {
        time: 0,
        power: 0,
        length: 0,
        celsius: 0,
        kelvin: 0,
        current: 0,
    };
    /// Time.
    pub const TIME: Dim = Dim {
        time: 1,
        ..Dim::NONE
    };

    /// Whether dimensionless.
    pub fn is_none(self) -> bool {
        self == Dim::NONE
    }

    fn zip(self, other: Dim, f: impl Fn(i8, i8) -> i8) -> Dim {
        Dim {
            time: f(self.time, other.time),
            power: f(self.power, other.power),
            length: f(self.length, other.length),
            celsius: f(self.celsius, other.celsius),
            kelvin: f(self.kelvin, other.kelvin),
            current: f(self.current, other.current),
        }
    }

    /// Dimension of a product.
    pub fn mul(self, other: Dim) -> Dim {
        self.zip(other, i8::saturating_add)
    }

    /// Dimension of a quotient.
    pub fn div(self, other: Dim) -> Dim {
        self.zip(other, i8::saturating_sub)
    }

    /// Dimension to the integer power `p`, if every exponent stays in range.
    pub fn powi(self, p: i8) -> Option<Dim> {
        let scaled = |e: i8| e.checked_mul(p);
        Some(Dim {
            time: scaled(self.time)?,
            power: scaled(self.power)?,
            length: scaled(self.length)?,
            celsius: scaled(self.celsius)?,
            kelvin: scaled(self.kelvin)?,
            current: scaled(self.current)?,
        })
    }

    /// Whether the two differ only by swapping °C and K (an absolute-scale mix-up).
    pub fn is_temperature_scale_mix(self, other: Dim) -> bool {
        self != other
            && (self.celsius != 0 || self.kelvin != 0)
            && Dim {
                celsius: self.kelvin,
                kelvin: self.celsius,
                ..self
            } == other
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let named = [
            (Dim::NONE, "dimensionless"),
            (Dim::TIME, "time"),
            (
                Dim {
                    power: 1,
                    ..Dim::NONE
                },
                "power",
            ),
            (
                Dim {
                    power: 1,
                    time: 1,
                    ..Dim::NONE
                },
                "energy",
            ),
            (
                Dim {
                    length: 1,
                    ..Dim::NONE
                },
                "length",
            ),
            (
                Dim {
                    celsius: 1,
                    ..Dim::NONE
                },
                "temperature in °C",
            ),
            (
                Dim {
                    kelvin: 1,
                    ..Dim::NONE
                },
                "temperature in K",
            ),
        ];
        if let Some((_, name)) = named.iter().find(|(d, _)| d == self) {
            return f.write_str(name);
        }
        let parts = [
            ("s", self.time),
            ("W", self.power),
            ("m", self.length),
            ("degC", self.celsius),
            ("K", self.kelvin),
            ("A", self.current),
        ];
        let mut first = true;
        for (sym, exp) in parts.iter().filter(|(_, e)| *e != 0) {
            if !first {
                f.write_str("·")?;
            }
            first = false;
            if *exp == 1 {
                f.write_str(sym)?;
            } else {
                write!(f, "{sym}^{exp}")?;
            }
        }
        Ok(())
    }
}

/// A known unit.
#[derive(Debug, PartialEq)]
pub(crate) struct Unit {
    /// The canonical symbol (what the HIR stores and the formatter prints).
    pub symbol: &'static str,
    /// Other spellings.
    pub aliases: &'static [&'static str],
    /// Its dimension.
    pub dim: Dim,
    /// Value of one of this unit in the dimension's base unit.
    pub factor: f64,
}

const fn unit(
    symbol: &'static str,
    aliases: &'static [&'static str],
    dim: Dim,
    factor: f64,
) -> Unit {
    Unit {
        symbol,
        aliases,
        dim,
        factor,
    }
}

const POWER: Dim = Dim {
    power: 1,
    ..Dim::NONE
};
const ENERGY: Dim = Dim {
    power: 1,
    time: 1,
    ..Dim::NONE
};
const LENGTH: Dim = Dim {
    length: 1,
    ..Dim::NONE
};
const CELSIUS: Dim = Dim {
    celsius: 1,
    ..Dim::NONE
};
const KELVIN: Dim = Dim {
    kelvin: 1,
    ..Dim::NONE
};
const CURRENT: Dim = Dim {
    current: 1,
    ..Dim::NONE
};
/// Volt = W / A.
const VOLTAGE: Dim = Dim {
    power: 1,
    current: -1,
    ..Dim::NONE
};
/// Pascal = J / m^3.
const PRESSURE: Dim = Dim {
    power: 1,
    time: 1,
    length: -3,
    ..Dim::NONE
};
const VOLUME: Dim = Dim {
    length: 3,
    ..Dim::NONE
};
/// Metres per second.
const SPEED: Dim = Dim {
    length: 1,
    time: -1,
    ..Dim::NONE
};

/// Per second.
const FREQUENCY: Dim = Dim {
    time: -1,
    ..Dim::NONE
};

/// Pascals per bar, and cubic metres per litre.
const BAR_PA: f64 = 1e5;
const LITRE_M3: f64 = 1e-3;

/// Seconds per minute and per hour.
const MINUTE_S: f64 = 60.0;
const HOUR_S: f64 = 3600.0;

/// Every unit the language knows.
pub(crate) static UNITS: &[Unit] = &[
    unit("ms", &[], Dim::TIME, 1e-3),
    unit("s", &["sec"], Dim::TIME, 1.0),
    unit("min", &[], Dim::TIME, MINUTE_S),
    unit("h", &["hr"], Dim::TIME, HOUR_S),
    unit("W", &[], POWER, 1.0),
    unit("kW", &[], POWER, 1e3),
    unit("MW", &[], POWER, 1e6),
    unit("J", &[], ENERGY, 1.0),
    unit("kJ", &[], ENERGY, 1e3),
    unit("MJ", &[], ENERGY, 1e6),
    unit("Wh", &[], ENERGY, HOUR_S),
    unit("kWh", &[], ENERGY, HOUR_S * 1e3),
    unit("mm", &[], LENGTH, 1e-3),
    unit("cm", &[], LENGTH, 1e-2),
    unit("m", &[], LENGTH, 1.0),
    unit("degC", &["°C"], CELSIUS, 1.0),
    unit("K", &[], KELVIN, 1.0),
    unit("mA", &[], CURRENT, 1e-3),
    unit("A", &[], CURRENT, 1.0),
    unit("mV", &[], VOLTAGE, 1e-3),
    unit("V", &[], VOLTAGE, 1.0),
    unit("kV", &[], VOLTAGE, 1e3),
    unit("Pa", &[], PRESSURE, 1.0),
    unit("kPa", &[], PRESSURE, 1e3),
    unit("bar", &[], PRESSURE, BAR_PA),
    unit("mbar", &[], PRESSURE, BAR_PA * 1e-3),
    unit("L", &["l"], VOLUME, LITRE_M3),
    // A one-symbol speed, kept beside `m/s` for files written before units could be
    // compound.
    unit("mps", &[], SPEED, 1.0),
    unit("Hz", &[], FREQUENCY, 1.0),
    // Angles and ratios are numbers (SI); the symbol scales them.
    unit("rad", &[], Dim::NONE, 1.0),
    unit("deg", &[], Dim::NONE, std::f64::consts::PI / 180.0),
    unit("percent", &["pct"], Dim::NONE, 1e-2),
];

/// Relative tolerance within which two unit scales are equal: scales are products of the
/// table's powers of ten and of user-declared values, exact up to a few roundings.
pub const SCALE_TOLERANCE: f64 = 1e-12;

/// A unit as a spec or a file resolves it: one of the table's, a product of their powers
/// (`m/s`, `cm^3/s`), or one the spec declares (`unit rpm = 0.1047 rad/s;`).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Resolved {
    /// The canonical symbol for a table unit (`degC` for `°C`), the text as written for a
    /// compound or declared one.
    pub symbol: Cow<'static, str>,
    /// Its dimension.
    pub dim: Dim,
    /// Value of one of this unit in the dimension's base unit.
    pub factor: f64,
}

impl From<&'static Unit> for Resolved {
    fn from(u: &'static Unit) -> Self {
        Resolved {
            symbol: Cow::Borrowed(u.symbol),
            dim: u.dim,
            factor: u.factor,
        }
    }
}

impl Resolved {
    /// Whether the two are the same unit: equal dimensions and scales (`m/s` is `mps`).
    pub fn same(&self, other: &Resolved) -> bool {
        self.dim == other.dim
            && (self.factor - other.factor).abs()
                <= SCALE_TOLERANCE * self.factor.abs().max(other.factor.abs())
    }
}

/// Why unit text was refused.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum UnitFault {
    /// A symbol neither the table nor the spec knows, with the closest known one.
    Unknown {
        /// The symbol.
        symbol: String,
        /// The table's closest symbol.
        suggestion: Option<&'static str>,
    },
    /// Not a product of powers (`cm^`, `/s`, `cm^x`), or a power out of range.
    Malformed,
}

/// Reads unit text: symbols, each with an optional integer power (`^3`, `^-2`), joined by
/// `*`, `·` or `/` (each `/` divides by the next factor only); `1` is a pure number (`1/s`).
/// A symbol is one of the table's or one that `declared` knows (a spec's own units).
pub(crate) fn resolve(
    text: &str,
    declared: &dyn Fn(&str) -> Option<Resolved>,
) -> Result<Resolved, UnitFault> {
    let text = text.trim();
    let symbol = |s: &str| -> Result<Resolved, UnitFault> {
        if s == "1" {
            return Ok(Resolved {
                symbol: Cow::Borrowed("1"),
                dim: Dim::NONE,
                factor: 1.0,
            });
        }
        lookup(s)
            .map(Resolved::from)
            .or_else(|| declared(s))
            .ok_or_else(|| UnitFault::Unknown {
                symbol: s.to_owned(),
                suggestion: suggest(s),
            })
    };
    if !text.contains(['*', '·', '/', '^']) {
        return if text.is_empty() {
            Err(UnitFault::Malformed)
        } else {
            symbol(text)
        };
    }
    let (mut dim, mut factor) = (Dim::NONE, 1.0_f64);
    let mut divide = false;
    let mut rest = text;
    loop {
        let end = rest.find(['*', '·', '/']).unwrap_or(rest.len());
        let (part, tail) = rest.split_at(end);
        let part = part.trim();
        let (name, power) = match part.split_once('^') {
            Some((s, p)) => (
                s.trim(),
                p.trim().parse::<i8>().map_err(|_| UnitFault::Malformed)?,
            ),
            None => (part, 1),
        };
        if name.is_empty() {
            return Err(UnitFault::Malformed);
        }
        let unit = symbol(name)?;
        let part_dim = unit.dim.powi(power).ok_or(UnitFault::Malformed)?;
        let part_factor = unit.factor.powi(i32::from(power));
        if divide {
            dim = dim.div(part_dim);
            factor /= part_factor;
        } else {
            dim = dim.mul(part_dim);
            factor *= part_factor;
        }
        let mut chars = tail.chars();
        match chars.next() {
            None => break,
            Some(sep) => {
                divide = sep == '/';
                rest = chars.as_str();
            }
        }
    }
    Ok(Resolved {
        symbol: Cow::Owned(text.to_owned()),
        dim,
        factor,
    })
}

/// [`resolve`] with the table's units only (files other than specs).
pub(crate) fn resolve_known(text: &str) -> Result<Resolved, UnitFault> {
    resolve(text, &|_| None)
}

/// Why `unit` cannot be a file's unit, as a help line (the closest known symbol and the known
/// ones), or `None` when it can: empty (no unit), a table unit or a product of their powers.
pub(crate) fn file_unit_problem(unit: &str) -> Option<String> {
    if unit.trim().is_empty() {
        return None;
    }
    match resolve_known(unit) {
        Ok(_) => None,
        Err(UnitFault::Unknown { symbol, suggestion }) => Some(match suggestion {
            Some(s) => format!(
                "`{symbol}` is not a known unit; did you mean `{s}`? known units: {} and products of their powers (`m/s`, `cm^3/s`); leave it empty for none",
                all_symbols()
            ),
            None => format!(
                "`{symbol}` is not a known unit; known units: {} and products of their powers (`m/s`, `cm^3/s`); leave it empty for none",
                all_symbols()
            ),
        }),
        Err(UnitFault::Malformed) => Some(
            "a unit is a product of symbols with integer powers, e.g. `m/s`, `cm^3/s` or `kW·h`; leave it empty for none".to_owned(),
        ),
    }
}

/// The unit spelled `text`, if known.
pub(crate) fn lookup(text: &str) -> Option<&'static Unit> {
    UNITS
        .iter()
        .find(|u| u.symbol == text || u.aliases.contains(&text))
}

/// Whether a spec signal's unit (`None`: unstated, binds to anything) and a model's or
/// plant's unit text name the same unit: equal dimensions and scales (`°C` is `degC`, `m/s`
/// is `mps`), or equal text for units the table does not know (a spec's declared ones).
pub(crate) fn same_unit(spec: Option<&str>, other: &str) -> bool {
    let Some(spec) = spec else {
        return true;
    };
    match (resolve_known(spec), resolve_known(other)) {
        (Ok(a), Ok(b)) => a.same(&b),
        _ => spec.trim() == other.trim(),
    }
}

/// Whether `text` is a known unit of power (`kW`): an input in one has an energy (the
/// reports of `crate::experiment::signal_report`).
pub(crate) fn is_power(text: &str) -> bool {
    resolve_known(text).is_ok_and(|u| u.dim == POWER)
}

/// Kelvin at 0 °C: the offset between the two absolute temperature scales (the help of
/// `stlc::check::temperature_scale` states it).
pub(crate) const CELSIUS_ZERO_K: f64 = 273.15;

/// An absolute temperature `value` in the base unit of `from` (°C or K) written on the other
/// scale: the value there and the table's symbol for it. `None` when `from` is not exactly
/// an absolute temperature (a rate in K/s converts without an offset, so not by this).
pub(crate) fn on_other_temperature_scale(value: f64, from: Dim) -> Option<(f64, &'static str)> {
    if from == CELSIUS {
        Some((value + CELSIUS_ZERO_K, "K"))
    } else if from == KELVIN {
        Some((value - CELSIUS_ZERO_K, "degC"))
    } else {
        None
    }
}

/// The known unit symbol closest to `text`, for "did you mean".
pub(crate) fn suggest(text: &str) -> Option<&'static str> {
    let candidates = UNITS
        .iter()
        .flat_map(|u| std::iter::once(u.symbol).chain(u.aliases.iter().copied()));
    crate::text::closest(text, candidates)
}

/// Every unit symbol, for help lines.
pub(crate) fn all_symbols() -> String {
    UNITS
        .iter()
        .map(|u| format!("`{}`", u.symbol))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The process units of issue 22: electric, pressure, volume, speed, angle and ratio, each
    /// scaled to its base as a physicist would.
    #[test]
    fn process_units_scale_to_their_base() {
        let factor = |s: &str| lookup(s).map(|u| u.factor);
        assert_eq!(factor("mV"), Some(1e-3));
        assert_eq!(factor("bar"), Some(1e5));
        assert_eq!(factor("kPa"), Some(1e3));
        assert_eq!(factor("L"), Some(1e-3));
        assert_eq!(factor("percent"), Some(1e-2));
        assert!((factor("deg").unwrap() - std::f64::consts::PI / 180.0).abs() < 1e-15);
        // V = W / A, Pa = J / m^3: a power is a voltage times a current.
        let (v, a, w) = (
            lookup("V").unwrap(),
            lookup("A").unwrap(),
            lookup("W").unwrap(),
        );
        assert_eq!(v.dim.mul(a.dim), w.dim);
        let (pa, l, j) = (
            lookup("Pa").unwrap(),
            lookup("L").unwrap(),
            lookup("J").unwrap(),
        );
        assert_eq!(pa.dim.mul(l.dim), j.dim);
        assert!(lookup("rad").unwrap().dim.is_none());
        assert_eq!(format!("{}", v.dim), "W·A^-1");
    }

    #[test]
    fn aliases_resolve_to_canonical_units() {
        assert_eq!(lookup("°C").map(|u| u.symbol), Some("degC"));
        assert_eq!(lookup("kW").map(|u| u.factor), Some(1e3));
        assert!(lookup("furlong").is_none());
    }

    /// Compound units are products of the table's powers, equal to their one-symbol names.
    #[test]
    fn compound_units_resolve_to_dimension_and_scale() {
        let speed = resolve_known("m/s").unwrap();
        assert!(speed.same(&resolve_known("mps").unwrap()));
        let flow = resolve_known("cm^3/s").unwrap();
        assert_eq!(flow.dim, VOLUME.div(Dim::TIME));
        assert!((flow.factor - 1e-6).abs() < 1e-20);
        assert!(
            resolve_known("1/s")
                .unwrap()
                .same(&resolve_known("Hz").unwrap())
        );
        assert!(
            resolve_known("kW·h")
                .unwrap()
                .same(&resolve_known("kWh").unwrap())
        );
        assert!(same_unit(Some("°C"), "degC"));
        assert!(!same_unit(Some("cm"), "m"));
        assert_eq!(resolve_known("m/"), Err(UnitFault::Malformed));
        assert_eq!(resolve_known("m^x"), Err(UnitFault::Malformed));
        assert!(matches!(
            resolve_known("furlong/s"),
            Err(UnitFault::Unknown { symbol, .. }) if symbol == "furlong"
        ));
        let rpm = Resolved {
            symbol: Cow::Borrowed("rpm"),
            dim: Dim::TIME.powi(-1).unwrap(),
            factor: 1.0 / 60.0,
        };
        let declared = |s: &str| (s == "rpm").then(|| rpm.clone());
        let per_minute = resolve("rpm/min", &declared).unwrap();
        assert_eq!(per_minute.dim, Dim::TIME.powi(-2).unwrap());
    }

    #[test]
    fn temperature_scales_are_distinct() {
        assert!(CELSIUS.is_temperature_scale_mix(KELVIN));
        assert!(!CELSIUS.is_temperature_scale_mix(CELSIUS));
        assert_eq!(POWER.mul(Dim::TIME), ENERGY);
    }
}
