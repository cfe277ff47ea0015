//! Units of the columns and signals analyses read, and their conversion to SI.
//!
//! A unit is read from a header's brackets (`load [kN]`, the form Bellows writes) or
//! from a name's suffix in the project's own style (`load_kn`, `height_mm`,
//! `pressure_mpa`, `seat_z_m_s2`, `accel_g`). A recording's signals carry theirs from
//! the DBC (`m/s^2`, `g`, `N`). An analysis asks for a [`Quantity`] and gets the
//! factor to SI, or an error that names the column and lists the spellings accepted.
//!
//! Conversions are exact where they can be: a unit smaller than SI's divides by the
//! ratio rather than multiplying by its inverse, so 415 mm is the double nearest
//! 0.415 m, and 36 km/h is 10 m/s.

use serde::Serialize;

/// What a column measures, as far as an analysis needs to know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// m.
    Length,
    /// Pa.
    Pressure,
    /// N.
    Force,
    /// kg (a load in kg is a weight: × g to N).
    Mass,
    /// m/s².
    Acceleration,
    /// m/s.
    Velocity,
    /// s.
    Time,
    /// Hz.
    Frequency,
}

impl Quantity {
    /// The SI unit's symbol.
    pub fn si(self) -> &'static str {
        match self {
            Quantity::Length => "m",
            Quantity::Pressure => "Pa",
            Quantity::Force => "N",
            Quantity::Mass => "kg",
            Quantity::Acceleration => "m/s²",
            Quantity::Velocity => "m/s",
            Quantity::Time => "s",
            Quantity::Frequency => "Hz",
        }
    }

    /// Its name with its article, for messages: "a length", "an acceleration".
    pub fn with_article(self) -> String {
        let name = self.name();
        let article = if name.starts_with(['a', 'e', 'i', 'o', 'u']) { "an" } else { "a" };
        format!("{article} {name}")
    }

    /// Its name, for messages.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Length => "length",
            Quantity::Pressure => "pressure",
            Quantity::Force => "force",
            Quantity::Mass => "mass",
            Quantity::Acceleration => "acceleration",
            Quantity::Velocity => "velocity",
            Quantity::Time => "time",
            Quantity::Frequency => "frequency",
        }
    }
}

/// Standard gravity, m/s² (CGPM 1901, exact): g as a unit of acceleration, and kg of
/// load to newtons.
pub const G_M_S2: f64 = 9.80665;

/// A unit Bellows converts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Unit {
    /// As it is printed: `mm`, `MPa`, `m/s²`.
    pub symbol: &'static str,
    /// What it measures.
    pub quantity: Quantity,
    /// Value in SI = value × `mul` / `div` (one of them 1).
    pub mul: f64,
    /// See `mul`.
    pub div: f64,
}

impl Unit {
    /// `v` in SI.
    pub fn to_si(&self, v: f64) -> f64 {
        v * self.mul / self.div
    }

    /// The factor to SI.
    pub fn factor(&self) -> f64 {
        self.mul / self.div
    }
}

/// One entry of the table of units: the unit, its spellings in brackets
/// (case-insensitive), and its name suffixes (lower case, after an underscore).
struct Known {
    unit: Unit,
    spellings: &'static [&'static str],
    suffixes: &'static [&'static str],
}

const fn unit(symbol: &'static str, quantity: Quantity, mul: f64, div: f64) -> Unit {
    Unit { symbol, quantity, mul, div }
}

const KNOWN: &[Known] = &[
    Known { unit: unit("m", Quantity::Length, 1.0, 1.0), spellings: &["m"], suffixes: &["m"] },
    Known { unit: unit("mm", Quantity::Length, 1.0, 1e3), spellings: &["mm"], suffixes: &["mm"] },
    Known { unit: unit("cm", Quantity::Length, 1.0, 1e2), spellings: &["cm"], suffixes: &["cm"] },
    Known { unit: unit("Pa", Quantity::Pressure, 1.0, 1.0), spellings: &["Pa"], suffixes: &["pa"] },
    Known { unit: unit("kPa", Quantity::Pressure, 1e3, 1.0), spellings: &["kPa"], suffixes: &["kpa"] },
    Known { unit: unit("MPa", Quantity::Pressure, 1e6, 1.0), spellings: &["MPa"], suffixes: &["mpa"] },
    Known { unit: unit("bar", Quantity::Pressure, 1e5, 1.0), spellings: &["bar"], suffixes: &["bar"] },
    Known { unit: unit("N", Quantity::Force, 1.0, 1.0), spellings: &["N"], suffixes: &["n"] },
    Known { unit: unit("kN", Quantity::Force, 1e3, 1.0), spellings: &["kN"], suffixes: &["kn"] },
    Known { unit: unit("kg", Quantity::Mass, 1.0, 1.0), spellings: &["kg"], suffixes: &["kg"] },
    Known {
        unit: unit("m/s²", Quantity::Acceleration, 1.0, 1.0),
        spellings: &["m/s^2", "m/s²", "m/s2", "m s-2", "m s^-2", "m·s⁻²"],
        suffixes: &["m_s2"],
    },
    Known { unit: unit("g", Quantity::Acceleration, G_M_S2, 1.0), spellings: &["g"], suffixes: &["g"] },
    Known { unit: unit("m/s", Quantity::Velocity, 1.0, 1.0), spellings: &["m/s"], suffixes: &["m_s"] },
    Known { unit: unit("km/h", Quantity::Velocity, 1.0, 3.6), spellings: &["km/h"], suffixes: &["km_h", "kmh"] },
    // `sec` and `min`: MTS 793 and TestSuite exports write them.
    Known { unit: unit("s", Quantity::Time, 1.0, 1.0), spellings: &["s", "sec"], suffixes: &["s"] },
    Known { unit: unit("ms", Quantity::Time, 1.0, 1e3), spellings: &["ms"], suffixes: &["ms"] },
    Known { unit: unit("min", Quantity::Time, 60.0, 1.0), spellings: &["min"], suffixes: &[] },
    Known { unit: unit("Hz", Quantity::Frequency, 1.0, 1.0), spellings: &["Hz"], suffixes: &["hz"] },
];

/// The unit written in brackets or a DBC's unit field, if Bellows knows it.
pub fn parse(text: &str) -> Option<Unit> {
    let text = text.trim();
    // Non-ASCII characters (`²`, `·`) compare exactly.
    KNOWN.iter().find(|k| k.spellings.iter().any(|s| s.eq_ignore_ascii_case(text))).map(|k| k.unit)
}

/// Where a column's unit came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// `name [unit]`.
    Brackets,
    /// `name_unit`.
    Suffix,
    /// Neither.
    None,
}

/// A header read: the name without a bracketed unit, and the unit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Header {
    /// The header as written.
    pub header: String,
    /// Without the bracketed unit; a suffix stays part of the name (`seat_z_m_s2`).
    pub name: String,
    /// The unit as written (bracket text or suffix), empty if none.
    pub written: String,
    /// The unit, if Bellows knows it.
    pub unit: Option<Unit>,
    /// Where the unit came from.
    pub source: Source,
}

/// Read `name [unit]` or `name_unit`. The longest known suffix wins (`_m_s2` over
/// `_s2`); a bracketed unit wins over a suffix.
pub fn header(h: &str) -> Header {
    let (name, bracket) = crate::table::split_header(h);
    if !bracket.is_empty() {
        return Header {
            header: h.to_string(),
            name: name.to_string(),
            written: bracket.to_string(),
            unit: parse(bracket),
            source: Source::Brackets,
        };
    }
    let lower = name.to_ascii_lowercase();
    let best = KNOWN
        .iter()
        .flat_map(|k| k.suffixes.iter().map(move |s| (k, *s)))
        .filter(|(_, s)| {
            lower.len() > s.len() + 1 && lower.ends_with(s) && lower.as_bytes()[lower.len() - s.len() - 1] == b'_'
        })
        .max_by_key(|(_, s)| s.len());
    match best {
        Some((k, s)) => Header {
            header: h.to_string(),
            name: name.to_string(),
            written: name[name.len() - s.len()..].to_string(),
            unit: Some(k.unit),
            source: Source::Suffix,
        },
        None => Header {
            header: h.to_string(),
            name: name.to_string(),
            written: String::new(),
            unit: None,
            source: Source::None,
        },
    }
}

/// How a unit of `quantity` can be written, for messages: `[mm]` or `_mm`, ….
pub fn spellings(quantity: Quantity) -> String {
    KNOWN
        .iter()
        .filter(|k| k.unit.quantity == quantity)
        .map(|k| match k.suffixes.first() {
            Some(suffix) => format!("[{}] or _{suffix}", k.spellings[0]),
            None => format!("[{}]", k.spellings[0]),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

impl Header {
    /// The factor from this column's unit to SI, for a column of `quantity` (a
    /// column of mass where a force is asked for is a weight: × g). An unknown or
    /// missing unit, or one of another quantity, is an error that says which
    /// spellings are accepted.
    pub fn si_factor(&self, quantity: Quantity) -> Result<Unit, String> {
        let want = match quantity {
            Quantity::Force => spellings(Quantity::Force) + ", " + &spellings(Quantity::Mass) + " (a weight)",
            q => spellings(q),
        };
        match self.unit {
            Some(u) if u.quantity == quantity => Ok(u),
            Some(u) if quantity == Quantity::Force && u.quantity == Quantity::Mass => {
                Ok(Unit { symbol: u.symbol, quantity: Quantity::Force, mul: u.mul * G_M_S2, div: u.div })
            }
            Some(u) => Err(format!(
                "column `{}` is in {} ({}), not {}; write its unit as one of {want}",
                self.header,
                u.symbol,
                u.quantity.with_article(),
                quantity.with_article()
            )),
            None if self.written.is_empty() => Err(format!(
                "column `{}` does not say its unit, and {} needs one: write it as one of {want}",
                self.header,
                quantity.with_article()
            )),
            None => Err(format!(
                "column `{}`: unit `{}` is not one Bellows converts for {}; write it as one of {want}",
                self.header,
                self.written,
                quantity.with_article()
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

    use super::*;

    /// Table 1 of the first seed paper typed as an engineer types it: heights in mm,
    /// pressures in MPa, loads in kg, as suffixes and in brackets alike, converted to
    /// SI exactly (415 mm is the double nearest 0.415 m; 0.5 MPa is 500,000 Pa; 1587 kg
    /// of load is 1587 × 9.80665 N).
    #[test]
    fn suffixes_and_brackets_convert_to_si() {
        for (h, q, v, si) in [
            ("height_mm", Quantity::Length, 415.0, 0.415),
            ("height [mm]", Quantity::Length, 415.0, 0.415),
            ("pressure_mpa", Quantity::Pressure, 0.5, 500_000.0),
            ("pressure [MPa]", Quantity::Pressure, 0.5, 500_000.0),
            ("pressure_bar", Quantity::Pressure, 5.0, 500_000.0),
            ("pressure_kpa", Quantity::Pressure, 639.5, 639_500.0),
            ("load_kn", Quantity::Force, 15.5, 15_500.0),
            ("load_kg", Quantity::Force, 1587.0, 1587.0 * 9.80665),
            ("load [kg]", Quantity::Force, 1587.0, 1587.0 * 9.80665),
            ("load_n", Quantity::Force, 100.0, 100.0),
            ("seat_z_m_s2", Quantity::Acceleration, 1.5, 1.5),
            ("seat_z [m/s^2]", Quantity::Acceleration, 1.5, 1.5),
            ("accel_g", Quantity::Acceleration, 0.5, 0.5 * 9.80665),
            ("speed_km_h", Quantity::Velocity, 36.0, 10.0),
            ("time_s", Quantity::Time, 2.5, 2.5),
        ] {
            let u = header(h).si_factor(q).unwrap_or_else(|e| panic!("{h}: {e}"));
            assert_eq!(u.to_si(v), si, "{h}");
        }
        assert_eq!(header("seat_z_m_s2").name, "seat_z_m_s2", "a suffix stays part of the name");
        assert_eq!(header("seat_z [m/s^2]").name, "seat_z");
        assert_eq!(header("seat_z_m_s2").written, "m_s2", "the longest suffix, not `_s2` or `_s`");
    }

    /// A column without a unit, with one Bellows does not know, or with one of
    /// another quantity is refused, and the message names the column and the
    /// accepted spellings.
    #[test]
    fn unknown_missing_and_wrong_units_are_refused_with_the_spellings() {
        let e = header("height").si_factor(Quantity::Length).unwrap_err();
        assert!(e.contains("`height`") && e.contains("does not say its unit") && e.contains("[mm] or _mm"), "{e}");
        let e = header("load [lbf]").si_factor(Quantity::Force).unwrap_err();
        assert!(e.contains("`lbf`") && e.contains("[kN] or _kn") && e.contains("[kg] or _kg"), "{e}");
        let e = header("test_state").si_factor(Quantity::Acceleration).unwrap_err();
        assert!(
            e.contains("does not say its unit") && e.contains("[m/s^2] or _m_s2") && e.contains("[g] or _g"),
            "{e}"
        );
        let e = header("stroke_mm").si_factor(Quantity::Acceleration).unwrap_err();
        assert!(e.contains("is in mm (a length), not an acceleration"), "{e}");
        // `_s` alone is no suffix, nor is a name that is only a suffix.
        assert_eq!(header("s").unit, None);
        assert_eq!(header("_mm").unit, None);
    }
}
