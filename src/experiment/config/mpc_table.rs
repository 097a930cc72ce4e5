//! The `[mpc]` table of an experiment config: TOML → [`MpcTable`] (the core's
//! [`MpcSettings`], the scalar shorthand that needs the spec to expand, and the harness's own
//! keys) → back to TOML or JSON in the per-signal form.
//!
//! The table deserializes into the core's [`MpcSettings`] itself: serde's derive reads every
//! key it knows (`horizon`, `policy`, `input_limits`, `[mpc.cost]`, ...), so unknown keys and
//! wrong types are reported by the same code, at the key's or the value's span, as anywhere
//! else in the file. A thin [`MapAccess`] in front of it ([`Split`]) takes the keys that are
//! not the core's off the stream before the derive sees them: the shorthand (`q`, `r`,
//! `reference`, `u_min`, `u_max`, `cost = "l1"`, `exact_tolerance`, `rates`, `max_moves`) and
//! the harness keys (`margin_auto`, `references`). Each value is read from the same
//! deserializer, so its errors keep their spans; serde's `flatten` would lose both the spans
//! and `deny_unknown_fields`. A shorthand key beside the per-signal key it abbreviates is an
//! error at the second of the two.

use std::collections::BTreeMap;

use serde::de::{
    self, DeserializeSeed, Deserializer, IntoDeserializer, MapAccess, Visitor,
    value::MapAccessDeserializer,
};
use serde::{Deserialize, Serialize, Serializer};

use crate::mpc::settings::{CostKind, CostSettings, InputCost, MpcSettings, RateLimit, Tolerance};

/// The paper's final time of the closed loop, seconds (Section 4.2): the `end_s` of a config
/// that gives none (the core's own default is an open-ended run).
pub const PAPER_END_S: f64 = 1200.0;

/// The `[mpc]` table: the core's settings, plus what a file may say that the core cannot
/// know without the spec or the predictor.
#[derive(Clone, Debug, PartialEq)]
pub struct MpcTable {
    /// The core's settings as the file gives them (per-signal cost terms and limits, the
    /// shorthand's spec-free keys already applied). Their `solver` is unused here: the
    /// solver is the config's `[solver]` table.
    pub settings: MpcSettings,
    /// Shorthand: output weight `Q` (`cost.outputs`); absent = the paper's 1 in the paper's
    /// experiment, 1 with a `reference` on a user's model. The shorthand keys (`q`, `r`,
    /// `reference`, `u_min`, `u_max`) need the spec to expand (the output term on its first
    /// output, the input terms and limits on every input:
    /// [`super::ExperimentConfig::mpc_settings`]), so they wait here until it is known.
    pub q: Option<f64>,
    /// Shorthand: input weight `R` (`cost.inputs`) of every input; absent = the paper's 10 in
    /// the paper's experiment, no input term on a user's model.
    pub r: Option<f64>,
    /// Shorthand: the output reference, in the output's unit (`cost.outputs`); absent = the
    /// paper's 40 degC in the paper's experiment, no output term on a user's model.
    pub reference: Option<f64>,
    /// Shorthand: the lower bound of every input (`input_limits`), intersected with the
    /// declared range.
    pub u_min: Option<f64>,
    /// Shorthand: the upper bound of every input (`input_limits`), as `u_min`.
    pub u_max: Option<f64>,
    /// Tighten each predicted sample by the predictor's validated error quantile at its
    /// depth (`--margin auto`), on top of `margin` and `margin_growth`. A harness key: the
    /// quantiles come from the predictor the harness fits or loads, which the core never
    /// sees; [`super::super::setup::resolve_margin`] writes them into
    /// [`MpcSettings::margin_per_depth`].
    pub margin_auto: bool,
    /// Time-varying references of tracked outputs: a CSV file, as `stlc mpc --references`
    /// takes it (relative to the working directory, as the other paths of the file); the flag
    /// replaces it. A harness key: the core takes the sampled values
    /// ([`crate::mpc::CostSettings::reference_schedules`]), and sampling them needs the run's
    /// period and length.
    pub references: Option<String>,
}

impl Default for MpcTable {
    fn default() -> Self {
        MpcTable {
            settings: MpcSettings {
                end_s: Some(PAPER_END_S),
                ..MpcSettings::default()
            },
            q: None,
            r: None,
            reference: None,
            u_min: None,
            u_max: None,
            margin_auto: false,
            references: None,
        }
    }
}

/// The keys of `[mpc]` that the core's settings do not have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum OwnKey {
    Q,
    R,
    Reference,
    UMin,
    UMax,
    /// `cost = "l1"` (the shorthand) or `[mpc.cost]` (the core's table).
    Cost,
    ExactTolerance,
    Rates,
    MaxMoves,
    MarginAuto,
    References,
}

impl OwnKey {
    fn of(name: &str) -> Option<Self> {
        Some(match name {
            "q" => OwnKey::Q,
            "r" => OwnKey::R,
            "reference" => OwnKey::Reference,
            "u_min" => OwnKey::UMin,
            "u_max" => OwnKey::UMax,
            "cost" => OwnKey::Cost,
            "exact_tolerance" => OwnKey::ExactTolerance,
            "rates" => OwnKey::Rates,
            "max_moves" => OwnKey::MaxMoves,
            "margin_auto" => OwnKey::MarginAuto,
            "references" => OwnKey::References,
            _ => return None,
        })
    }
}

/// Each shorthand key (dotted, under `mpc.`) and the per-signal key it abbreviates.
const ABBREVIATES: [(&str, &str); 9] = [
    ("q", "cost.outputs"),
    ("reference", "cost.outputs"),
    ("r", "cost.inputs"),
    ("u_min", "input_limits"),
    ("u_max", "input_limits"),
    ("exact_tolerance", "cost.exact_tolerance"),
    ("rates", "cost.rates"),
    ("max_moves", "rate_limits"),
    ("references", "cost.reference_schedules"),
];

/// What the table holds besides the core's keys, collected while the derive reads those.
#[derive(Default)]
struct Side {
    /// The keys seen so far, dotted below `mpc.` (`q`, `cost.outputs`).
    seen: Vec<String>,
    q: Option<f64>,
    r: Option<f64>,
    reference: Option<f64>,
    u_min: Option<f64>,
    u_max: Option<f64>,
    cost: Option<CostValue>,
    exact_tolerance: Option<f64>,
    rates: Option<BTreeMap<String, f64>>,
    max_moves: Option<BTreeMap<String, f64>>,
    margin_auto: bool,
    references: Option<String>,
}

impl Side {
    /// Records `key` (dotted below `mpc.`), refusing it beside the key it abbreviates or
    /// that abbreviates it, and `solver`, which is the config's own table.
    fn record<E: de::Error>(&mut self, key: &str) -> Result<(), E> {
        if key == "solver" {
            return Err(E::custom(
                "`mpc.solver` is not a key: the solver settings are the `[solver]` table",
            ));
        }
        for (short, long) in ABBREVIATES {
            let other = if key == short {
                long
            } else if key == long {
                short
            } else {
                continue;
            };
            if self.seen.iter().any(|s| s == other) {
                return Err(E::custom(format!(
                    "`mpc.{short}` and `mpc.{long}` both set the same term: `{short}` is a \
                     shorthand for `{long}` (expanded on the spec's first output or every \
                     input); keep one of them"
                )));
            }
        }
        self.seen.push(key.to_owned());
        Ok(())
    }

    /// Reads the value of `key` from `map`.
    fn take<'de, A: MapAccess<'de>>(&mut self, key: OwnKey, map: &mut A) -> Result<(), A::Error> {
        match key {
            OwnKey::Q => self.q = Some(map.next_value()?),
            OwnKey::R => self.r = Some(map.next_value()?),
            OwnKey::Reference => self.reference = Some(map.next_value()?),
            OwnKey::UMin => self.u_min = Some(map.next_value()?),
            OwnKey::UMax => self.u_max = Some(map.next_value()?),
            OwnKey::Cost => {
                let seen = std::mem::take(&mut self.seen);
                let mut seed = CostSeed { seen };
                let value = map.next_value_seed(&mut seed)?;
                self.seen = seed.seen;
                self.cost = Some(value);
            }
            OwnKey::ExactTolerance => self.exact_tolerance = Some(map.next_value()?),
            OwnKey::Rates => self.rates = Some(map.next_value()?),
            OwnKey::MaxMoves => self.max_moves = Some(map.next_value()?),
            OwnKey::MarginAuto => self.margin_auto = map.next_value()?,
            OwnKey::References => self.references = Some(map.next_value()?),
        }
        Ok(())
    }

    /// The table, from the core's settings the derive read and what was set aside.
    fn finish(self, mut settings: MpcSettings) -> MpcTable {
        match self.cost {
            Some(CostValue::Kind(kind)) => settings.cost.kind = kind,
            Some(CostValue::Table(cost)) => settings.cost = cost,
            None => {}
        }
        if let Some(t) = self.exact_tolerance {
            settings.cost.exact_tolerance = Tolerance(t);
        }
        // A BTreeMap: the terms in the order of the input names, as they always were.
        if let Some(rates) = self.rates {
            settings.cost.rates = rates
                .into_iter()
                .map(|(input, weight)| InputCost { input, weight })
                .collect();
        }
        if let Some(moves) = self.max_moves {
            settings.rate_limits = moves
                .into_iter()
                .map(|(input, max)| RateLimit { input, max })
                .collect();
        }
        // A config file states a closed loop to an end: the paper's when it gives none.
        if settings.end_s.is_none() {
            settings.end_s = Some(PAPER_END_S);
        }
        MpcTable {
            settings,
            q: self.q,
            r: self.r,
            reference: self.reference,
            u_min: self.u_min,
            u_max: self.u_max,
            margin_auto: self.margin_auto,
            references: self.references,
        }
    }
}

/// The value of `cost`: the shorthand `"exact"` / `"l1"`, or the core's `[mpc.cost]` table.
enum CostValue {
    Kind(CostKind),
    Table(CostSettings),
}

/// Reads `cost`; the keys of a `[mpc.cost]` table are recorded as `cost.<key>`.
struct CostSeed {
    seen: Vec<String>,
}

impl<'de> DeserializeSeed<'de> for &mut CostSeed {
    type Value = CostValue;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<CostValue, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for &mut CostSeed {
    type Value = CostValue;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("`\"exact\"`, `\"l1\"` or a table of cost terms")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<CostValue, E> {
        CostKind::deserialize(v.into_deserializer()).map(CostValue::Kind)
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<CostValue, A::Error> {
        let mut side = Side {
            seen: std::mem::take(&mut self.seen),
            ..Side::default()
        };
        let split = Split {
            map,
            side: &mut side,
            prefix: "cost.",
        };
        let cost = CostSettings::deserialize(MapAccessDeserializer::new(split))?;
        self.seen = side.seen;
        Ok(CostValue::Table(cost))
    }
}

/// A key of the table: one the derive reads, or one of [`OwnKey`].
enum Key<V> {
    Field(V),
    Own(OwnKey),
}

/// Reads a key name once: records it, and hands it to the derive's seed unless it is one of
/// [`OwnKey`]. Run inside the deserializer's own key step, so that every error here (a
/// conflict, an unknown key) carries the key's span.
struct KeySeed<'a, K> {
    seed: &'a mut Option<K>,
    side: &'a mut Side,
    prefix: &'static str,
}

impl<'de, K: DeserializeSeed<'de>> DeserializeSeed<'de> for KeySeed<'_, K> {
    type Value = Key<K::Value>;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        let name = String::deserialize(d)?;
        self.side.record(&format!("{}{name}", self.prefix))?;
        // Only the top level of `[mpc]` has keys of its own; `[mpc.cost]` is the core's alone.
        if self.prefix.is_empty()
            && let Some(own) = OwnKey::of(&name)
        {
            return Ok(Key::Own(own));
        }
        let seed = self
            .seed
            .take()
            .ok_or_else(|| de::Error::custom("a key was read twice"))?;
        seed.deserialize(name.into_deserializer()).map(Key::Field)
    }
}

/// The table's entries as the derive of the core's settings sees them: [`OwnKey`]s are read
/// into [`Side`] on the way and never reach it.
struct Split<'a, A> {
    map: A,
    side: &'a mut Side,
    prefix: &'static str,
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for Split<'_, A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        let mut seed = Some(seed);
        loop {
            let key = self.map.next_key_seed(KeySeed {
                seed: &mut seed,
                side: self.side,
                prefix: self.prefix,
            })?;
            match key {
                None => return Ok(None),
                Some(Key::Field(k)) => return Ok(Some(k)),
                Some(Key::Own(own)) => self.side.take(own, &mut self.map)?,
            }
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.map.next_value_seed(seed)
    }
}

struct TableVisitor;

impl<'de> Visitor<'de> for TableVisitor {
    type Value = MpcTable;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("the `[mpc]` table")
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<MpcTable, A::Error> {
        let mut side = Side::default();
        let split = Split {
            map,
            side: &mut side,
            prefix: "",
        };
        let settings = MpcSettings::deserialize(MapAccessDeserializer::new(split))?;
        Ok(side.finish(settings))
    }
}

impl<'de> Deserialize<'de> for MpcTable {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(TableVisitor)
    }
}

/// Written in the per-signal form the table was read into: the core's settings without
/// `solver` (the `[solver]` table), then whatever shorthand and harness keys are set. Read
/// back, it is the same table.
impl Serialize for MpcTable {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::Error as _;
        let mut table = toml::Table::try_from(&self.settings).map_err(S::Error::custom)?;
        table.remove("solver");
        // Empty lists are the defaults; left out, they cannot collide with a shorthand key.
        let drop_empty = |t: &mut toml::Table| {
            t.retain(|_, v| !matches!(v, toml::Value::Array(a) if a.is_empty()));
        };
        drop_empty(&mut table);
        if let Some(toml::Value::Table(cost)) = table.get_mut("cost") {
            drop_empty(cost);
        }
        for (key, value) in [
            ("q", self.q),
            ("r", self.r),
            ("reference", self.reference),
            ("u_min", self.u_min),
            ("u_max", self.u_max),
        ] {
            if let Some(v) = value {
                table.insert(key.to_owned(), toml::Value::Float(v));
            }
        }
        if self.margin_auto {
            table.insert("margin_auto".to_owned(), toml::Value::Boolean(true));
        }
        if let Some(r) = &self.references {
            table.insert("references".to_owned(), toml::Value::String(r.clone()));
        }
        table.serialize(s)
    }
}
