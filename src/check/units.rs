//! Units of measurement: the table of known unit symbols, dimensions as exponent vectors,
//! and the scale of each unit relative to its dimension's base unit.
//!
//! Values are converted to base units (s, W, J = W·s, m) while checking and back to the
//! declared unit of a signal or the unit of a comparison when the HIR is built. Absolute
//! temperatures in °C and K are distinct dimensions: converting between them needs an
//! offset, which an affine MILP predicate could carry but a user rarely means; `check`
//! reports the mix instead.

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
    // A one-symbol speed: `m/s` cannot be written in a declaration (a unit is one symbol).
    unit("mps", &[], SPEED, 1.0),
    // Angles and ratios are numbers (SI); the symbol scales them.
    unit("rad", &[], Dim::NONE, 1.0),
    unit("deg", &[], Dim::NONE, std::f64::consts::PI / 180.0),
    unit("percent", &["pct"], Dim::NONE, 1e-2),
];

/// The unit spelled `text`, if known.
pub(crate) fn lookup(text: &str) -> Option<&'static Unit> {
    UNITS
        .iter()
        .find(|u| u.symbol == text || u.aliases.contains(&text))
}

/// Whether a spec signal's unit (`None`: unstated, binds to anything) and a model's or
/// plant's unit text name the same unit: equal symbols after resolving aliases (`°C` is
/// `degC`), or equal text for units the table does not know.
pub(crate) fn same_unit(spec: Option<&str>, other: &str) -> bool {
    let Some(spec) = spec else {
        return true;
    };
    match (lookup(spec.trim()), lookup(other.trim())) {
        (Some(a), Some(b)) => a.symbol == b.symbol,
        _ => spec.trim() == other.trim(),
    }
}

/// Whether `text` is a known unit of power (`kW`): an input in one has an energy.
pub(crate) fn is_power(text: &str) -> bool {
    lookup(text.trim()).is_some_and(|u| u.dim == POWER)
}

/// The known unit symbol closest to `text`, for "did you mean".
pub(crate) fn suggest(text: &str) -> Option<&'static str> {
    let candidates = UNITS
        .iter()
        .flat_map(|u| std::iter::once(u.symbol).chain(u.aliases.iter().copied()));
    crate::check::suggest::closest(text, candidates)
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

    #[test]
    fn temperature_scales_are_distinct() {
        assert!(CELSIUS.is_temperature_scale_mix(KELVIN));
        assert!(!CELSIUS.is_temperature_scale_mix(CELSIUS));
        assert_eq!(POWER.mul(Dim::TIME), ENERGY);
    }
}
