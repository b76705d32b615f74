//! The unit table: unit names as loggers and users write them (`km/h`, `G`, `deg/s`,
//! `kPa`, `%` …) → the SI value = raw·scale + offset, and the quantity they measure.
//! One table for the built-in logger maps and for `unit = "…"` keys in user maps.
//! Lookup ignores case, spaces and the spelling variants loggers use (`kph`, `m/s^2`,
//! `°/s`, `degC`, `Degrees` …).

/// What a unit measures (the SI unit it converts to).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// m/s
    Speed,
    /// m/s²
    Acceleration,
    /// fraction 0..1
    Ratio,
    /// rad/s
    AngularRate,
    /// Pa
    Pressure,
    /// rad
    Angle,
    /// m
    Length,
    /// s
    Time,
    /// K
    Temperature,
    /// V
    Voltage,
    /// 1/s (engine and wheel rotational speed as revolutions)
    Frequency,
}

impl Quantity {
    /// What it is, in words.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Speed => "speed",
            Quantity::Acceleration => "acceleration",
            Quantity::Ratio => "ratio",
            Quantity::AngularRate => "angular rate",
            Quantity::Pressure => "pressure",
            Quantity::Angle => "angle",
            Quantity::Length => "length",
            Quantity::Time => "time",
            Quantity::Temperature => "temperature",
            Quantity::Voltage => "voltage",
            Quantity::Frequency => "frequency",
        }
    }

    /// The SI unit symbol the scale converts to.
    pub fn si_unit(self) -> &'static str {
        match self {
            Quantity::Speed => "m/s",
            Quantity::Acceleration => "m/s^2",
            Quantity::Ratio => "1",
            Quantity::AngularRate => "rad/s",
            Quantity::Pressure => "Pa",
            Quantity::Angle => "rad",
            Quantity::Length => "m",
            Quantity::Time => "s",
            Quantity::Temperature => "K",
            Quantity::Voltage => "V",
            Quantity::Frequency => "1/s",
        }
    }
}

/// How a unit converts to SI: SI value = raw·scale + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    pub quantity: Quantity,
    pub scale: f64,
    pub offset: f64,
}

/// Standard gravity [m/s²] (the `g` of accelerometers).
pub const G0: f64 = 9.80665;

const DEG: f64 = std::f64::consts::PI / 180.0;

/// (canonical spellings, quantity, scale, offset). Aliases are matched after
/// [`normalise`]; keep them in that form (lower case, no spaces, `/` kept).
const TABLE: &[(&[&str], Quantity, f64, f64)] = &[
    (&["m/s", "mps", "ms^-1", "ms-1"], Quantity::Speed, 1.0, 0.0),
    (
        &["km/h", "kph", "kmh", "km/hr", "kmph"],
        Quantity::Speed,
        1.0 / 3.6,
        0.0,
    ),
    (&["mph", "mi/h"], Quantity::Speed, 0.44704, 0.0),
    (&["ft/s", "fps"], Quantity::Speed, 0.3048, 0.0),
    (
        &["kn", "kt", "knot", "knots"],
        Quantity::Speed,
        1852.0 / 3600.0,
        0.0,
    ),
    (&["g", "gs"], Quantity::Acceleration, G0, 0.0),
    (
        &["m/s^2", "m/s2", "m/s/s", "ms^-2", "ms-2", "mps2"],
        Quantity::Acceleration,
        1.0,
        0.0,
    ),
    (&["ft/s^2", "ft/s2"], Quantity::Acceleration, 0.3048, 0.0),
    (&["%", "pct", "percent"], Quantity::Ratio, 0.01, 0.0),
    (&["ratio", "fraction", "1"], Quantity::Ratio, 1.0, 0.0),
    (
        &[
            "deg/s",
            "dps",
            "°/s",
            "degrees/s",
            "deg/sec",
            "degs^-1",
            "deg_sec",
            "deg_s",
        ],
        Quantity::AngularRate,
        DEG,
        0.0,
    ),
    (
        &["rad/s", "rads^-1", "rad/sec"],
        Quantity::AngularRate,
        1.0,
        0.0,
    ),
    (&["pa"], Quantity::Pressure, 1.0, 0.0),
    (&["hpa", "mbar"], Quantity::Pressure, 100.0, 0.0),
    (&["kpa"], Quantity::Pressure, 1e3, 0.0),
    (&["mpa"], Quantity::Pressure, 1e6, 0.0),
    (&["bar"], Quantity::Pressure, 1e5, 0.0),
    (
        &["psi", "lb/in^2", "lbf/in^2"],
        Quantity::Pressure,
        6894.757293168361,
        0.0,
    ),
    (
        &["deg", "degree", "degrees", "°"],
        Quantity::Angle,
        DEG,
        0.0,
    ),
    (&["rad", "radian", "radians"], Quantity::Angle, 1.0, 0.0),
    (
        &["m", "meter", "meters", "metre", "metres"],
        Quantity::Length,
        1.0,
        0.0,
    ),
    (&["km"], Quantity::Length, 1e3, 0.0),
    (&["cm"], Quantity::Length, 1e-2, 0.0),
    (&["mm"], Quantity::Length, 1e-3, 0.0),
    (&["mi", "mile", "miles"], Quantity::Length, 1609.344, 0.0),
    (&["ft", "feet"], Quantity::Length, 0.3048, 0.0),
    (&["in", "inch"], Quantity::Length, 0.0254, 0.0),
    (
        &["s", "sec", "secs", "second", "seconds"],
        Quantity::Time,
        1.0,
        0.0,
    ),
    (&["ms", "msec"], Quantity::Time, 1e-3, 0.0),
    (&["min"], Quantity::Time, 60.0, 0.0),
    (&["h", "hr"], Quantity::Time, 3600.0, 0.0),
    (&["k", "kelvin"], Quantity::Temperature, 1.0, 0.0),
    (
        &["c", "°c", "degc", "celsius"],
        Quantity::Temperature,
        1.0,
        273.15,
    ),
    (
        &["f", "°f", "degf", "fahrenheit"],
        Quantity::Temperature,
        5.0 / 9.0,
        273.15 - 32.0 * 5.0 / 9.0,
    ),
    (&["v", "volt", "volts"], Quantity::Voltage, 1.0, 0.0),
    (&["mv"], Quantity::Voltage, 1e-3, 0.0),
    (&["hz"], Quantity::Frequency, 1.0, 0.0),
    (
        &["rpm", "rev/min", "1/min"],
        Quantity::Frequency,
        1.0 / 60.0,
        0.0,
    ),
];

/// The lookup form of a unit name: lower case, no spaces, `²` as `^2`, `·` dropped.
pub fn normalise(unit: &str) -> String {
    unit.trim()
        .chars()
        .filter(|c| !c.is_whitespace() && *c != '·')
        .flat_map(|c| c.to_lowercase())
        .collect::<String>()
        .replace('²', "^2")
}

/// The SI conversion of a unit name, or `None` when the table does not know it.
pub fn lookup(unit: &str) -> Option<Unit> {
    let u = normalise(unit);
    if u.is_empty() {
        return None;
    }
    TABLE
        .iter()
        .find(|(names, ..)| names.contains(&u.as_str()))
        .map(|&(_, quantity, scale, offset)| Unit {
            quantity,
            scale,
            offset,
        })
}

/// The conversion of `unit` when it measures `quantity`; `None` for an unknown unit or
/// one of another quantity (`km/h` asked for as a pressure).
pub fn lookup_as(unit: &str, quantity: Quantity) -> Option<Unit> {
    lookup(unit).filter(|u| u.quantity == quantity)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn si(unit: &str, raw: f64) -> f64 {
        let u = lookup(unit).unwrap_or_else(|| panic!("unknown unit {unit}"));
        raw * u.scale + u.offset
    }

    #[test]
    fn converts_the_units_loggers_write() {
        assert!((si("km/h", 36.0) - 10.0).abs() < 1e-12);
        assert!((si("KPH", 36.0) - 10.0).abs() < 1e-12);
        assert!((si("mph", 100.0) - 44.704).abs() < 1e-12);
        assert!((si("G", 1.0) - 9.80665).abs() < 1e-12);
        assert!((si("m/s²", 2.0) - 2.0).abs() < 1e-12);
        assert!((si("m/s^2", 2.0) - 2.0).abs() < 1e-12);
        assert!((si("%", 50.0) - 0.5).abs() < 1e-12);
        assert!((si("deg/s", 180.0) - std::f64::consts::PI).abs() < 1e-12);
        assert!((si("°/s", 90.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((si("bar", 1.5) - 1.5e5).abs() < 1e-9);
        assert!((si("kPa", 101.325) - 101_325.0).abs() < 1e-9);
        assert!((si("psi", 1.0) - 6894.757293168361).abs() < 1e-9);
        assert!((si("km", 2.5) - 2500.0).abs() < 1e-9);
        assert!((si("Degrees", 180.0) - std::f64::consts::PI).abs() < 1e-12);
        assert!((si("C", 20.0) - 293.15).abs() < 1e-9);
        assert!((si("degF", 212.0) - 373.15).abs() < 1e-9);
        assert!((si("rpm", 6000.0) - 100.0).abs() < 1e-9);
        assert!((si(" Km / H ", 72.0) - 20.0).abs() < 1e-12);
    }

    #[test]
    fn refuses_unknown_units_and_other_quantities() {
        assert!(lookup("furlong/fortnight").is_none());
        assert!(lookup("").is_none());
        assert!(lookup_as("km/h", Quantity::Pressure).is_none());
        assert_eq!(
            lookup_as("psi", Quantity::Pressure).map(|u| u.quantity),
            Some(Quantity::Pressure)
        );
        // "m" is a length and "ms" a time, not metres per second.
        assert_eq!(lookup("ms").unwrap().quantity, Quantity::Time);
    }
}
