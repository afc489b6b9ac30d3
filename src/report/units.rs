//! Display units of the HTML report (`analyze --units`): the industry's
//! conventions per quantity, so a reader sees `16.0 µm pk-pk` instead of
//! `7.993e-6 m 0-pk`.
//!
//! The analysis and the JSON stay in the channel's own unit with 0-pk
//! spectral amplitudes (a stable schema); only the page converts. A
//! spectral line of 0-pk amplitude `A` reads `2 A` pk-pk and `A / sqrt 2`
//! RMS (exact for a sinusoid, which is what one line is). Waveforms,
//! orbits and their axes are instantaneous values: they take the unit's
//! scale only.
//!
//! Conventions (API 670 / Bently displacement pk-pk, ISO 20816 velocity
//! RMS, accelerometers 0-pk): the default `metric` preset is µm pk-pk,
//! mm/s RMS and m/s² 0-pk; `imperial` is mil pk-pk, in/s 0-pk and g 0-pk;
//! `si` keeps m, m/s and m/s² 0-pk.

/// Standard gravity, m/s² (ISO 80000-3).
pub const G: f64 = 9.806_65;

/// How a spectral line's amplitude is stated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Amplitude {
    ZeroPeak,
    PeakPeak,
    Rms,
}

impl Amplitude {
    /// Factor from a 0-pk line amplitude.
    pub fn from_zero_peak(self) -> f64 {
        match self {
            Amplitude::ZeroPeak => 1.0,
            Amplitude::PeakPeak => 2.0,
            Amplitude::Rms => std::f64::consts::FRAC_1_SQRT_2,
        }
    }

    fn label(self) -> &'static str {
        match self {
            Amplitude::ZeroPeak => "0-pk",
            Amplitude::PeakPeak => "pk-pk",
            Amplitude::Rms => "RMS",
        }
    }
}

/// One quantity's display unit: its name, its size in SI units and the
/// amplitude convention of its spectral lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitChoice {
    pub name: &'static str,
    /// Size of one display unit in SI units (m, m/s or m/s²).
    pub si: f64,
    pub amplitude: Amplitude,
}

/// The display units of the three motion quantities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisplayUnits {
    pub displacement: UnitChoice,
    pub velocity: UnitChoice,
    pub acceleration: UnitChoice,
}

const fn u(name: &'static str, si: f64, amplitude: Amplitude) -> UnitChoice {
    UnitChoice {
        name,
        si,
        amplitude,
    }
}

/// Every accepted token: `(token, quantity 0/1/2, choice)`.
const TOKENS: &[(&str, usize, UnitChoice)] = &[
    ("um-pp", 0, u("µm", 1e-6, Amplitude::PeakPeak)),
    ("um-pk", 0, u("µm", 1e-6, Amplitude::ZeroPeak)),
    ("um-rms", 0, u("µm", 1e-6, Amplitude::Rms)),
    ("mil-pp", 0, u("mil", 25.4e-6, Amplitude::PeakPeak)),
    ("mil-pk", 0, u("mil", 25.4e-6, Amplitude::ZeroPeak)),
    ("mm-pp", 0, u("mm", 1e-3, Amplitude::PeakPeak)),
    ("m-pk", 0, u("m", 1.0, Amplitude::ZeroPeak)),
    ("mm/s-rms", 1, u("mm/s", 1e-3, Amplitude::Rms)),
    ("mm/s-pk", 1, u("mm/s", 1e-3, Amplitude::ZeroPeak)),
    ("in/s-pk", 1, u("in/s", 25.4e-3, Amplitude::ZeroPeak)),
    ("in/s-rms", 1, u("in/s", 25.4e-3, Amplitude::Rms)),
    ("m/s-pk", 1, u("m/s", 1.0, Amplitude::ZeroPeak)),
    ("g-pk", 2, u("g", G, Amplitude::ZeroPeak)),
    ("g-rms", 2, u("g", G, Amplitude::Rms)),
    ("m/s2-pk", 2, u("m/s²", 1.0, Amplitude::ZeroPeak)),
    ("m/s2-rms", 2, u("m/s²", 1.0, Amplitude::Rms)),
];

fn token(t: &str) -> Option<(usize, UnitChoice)> {
    // `g` and `m/s2` alone mean their 0-pk form.
    let t = match t {
        "g" => "g-pk",
        "m/s2" => "m/s2-pk",
        o => o,
    };
    TOKENS
        .iter()
        .find(|(k, _, _)| *k == t)
        .map(|(_, q, c)| (*q, *c))
}

impl Default for DisplayUnits {
    /// The `metric` preset.
    fn default() -> Self {
        DisplayUnits::preset("metric").unwrap_or(DisplayUnits::SI)
    }
}

impl DisplayUnits {
    /// The channels' own SI units, 0-pk (the JSON's convention).
    pub const SI: DisplayUnits = DisplayUnits {
        displacement: u("m", 1.0, Amplitude::ZeroPeak),
        velocity: u("m/s", 1.0, Amplitude::ZeroPeak),
        acceleration: u("m/s²", 1.0, Amplitude::ZeroPeak),
    };

    fn preset(name: &str) -> Option<DisplayUnits> {
        let pick = |a, b, c| {
            Some(DisplayUnits {
                displacement: token(a)?.1,
                velocity: token(b)?.1,
                acceleration: token(c)?.1,
            })
        };
        match name {
            "metric" => pick("um-pp", "mm/s-rms", "m/s2-pk"),
            "imperial" => pick("mil-pp", "in/s-pk", "g-pk"),
            "si" => Some(DisplayUnits::SI),
            _ => None,
        }
    }

    /// Parses `--units`: a preset (`metric`, `imperial`, `si`) optionally
    /// followed by per-quantity tokens that override it, comma-separated,
    /// e.g. `imperial,mm/s-rms` or `um-pp,g`.
    pub fn parse(text: &str) -> Result<DisplayUnits, String> {
        let mut out = DisplayUnits::default();
        for (i, t) in text.split(',').map(str::trim).enumerate() {
            if let Some(p) = DisplayUnits::preset(t) {
                if i > 0 {
                    return Err(format!(
                        "--units `{text}`: the preset `{t}` must come first"
                    ));
                }
                out = p;
                continue;
            }
            let Some((q, c)) = token(t) else {
                let all: Vec<&str> = TOKENS.iter().map(|(k, _, _)| *k).collect();
                return Err(format!(
                    "--units `{text}`: unknown unit `{t}`; expected a preset (metric, imperial, si) \
                     and/or any of {}, g, m/s2",
                    all.join(", ")
                ));
            };
            match q {
                0 => out.displacement = c,
                1 => out.velocity = c,
                _ => out.acceleration = c,
            }
        }
        Ok(out)
    }

    /// How a channel recorded in `unit` is shown. Units that are not a
    /// displacement, velocity or acceleration (volts, pascals ...) are
    /// shown as recorded, 0-pk.
    pub fn for_unit(&self, unit: &str) -> Display {
        // (quantity, size of the channel's unit in SI)
        let q = match unit.trim() {
            "m" => Some((0, 1.0)),
            "mm" => Some((0, 1e-3)),
            "um" | "µm" => Some((0, 1e-6)),
            "mil" => Some((0, 25.4e-6)),
            "m/s" => Some((1, 1.0)),
            "mm/s" => Some((1, 1e-3)),
            "in/s" | "ips" => Some((1, 25.4e-3)),
            "m/s^2" | "m/s2" | "m/s²" => Some((2, 1.0)),
            "g" => Some((2, G)),
            _ => None,
        };
        match q {
            Some((k, size)) => {
                let c = [self.displacement, self.velocity, self.acceleration][k];
                Display {
                    unit: c.name.to_string(),
                    scale: size / c.si,
                    amplitude: c.amplitude,
                }
            }
            None => Display {
                unit: unit.to_string(),
                scale: 1.0,
                amplitude: Amplitude::ZeroPeak,
            },
        }
    }
}

/// The display of one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Display {
    /// Display unit, e.g. `µm`.
    pub unit: String,
    /// Display value per channel value.
    pub scale: f64,
    pub amplitude: Amplitude,
}

impl Display {
    /// An instantaneous value (waveform, orbit) in the display unit.
    pub fn value(&self, v: f64) -> f64 {
        v * self.scale
    }

    /// A 0-pk line amplitude in the display unit and convention.
    pub fn line(&self, zero_peak: f64) -> f64 {
        zero_peak * self.scale * self.amplitude.from_zero_peak()
    }

    /// The label of line amplitudes, e.g. `µm pk-pk`.
    pub fn line_unit(&self) -> String {
        format!("{} {}", self.unit, self.amplitude.label())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metric_default_converts_displacement_velocity_acceleration() {
        let d = DisplayUnits::default();
        let p = d.for_unit("m");
        // 8 µm 0-pk line is 16 µm pk-pk.
        assert!((p.line(8e-6) - 16.0).abs() < 1e-9);
        assert_eq!(p.line_unit(), "µm pk-pk");
        assert!((p.value(-3e-6) + 3.0).abs() < 1e-12);
        let v = d.for_unit("m/s");
        // 10 mm/s 0-pk sinusoid: 7.071 mm/s RMS.
        assert!((v.line(0.01) - 7.0710678).abs() < 1e-6);
        let a = d.for_unit("m/s^2");
        assert!((a.line(2.5) - 2.5).abs() < 1e-12);
        assert_eq!(a.line_unit(), "m/s² 0-pk");
    }

    #[test]
    fn imperial_and_overrides() {
        let d = DisplayUnits::parse("imperial").unwrap();
        // 25.4 µm 0-pk = 2 mil pk-pk; 1 g = 9.80665 m/s².
        assert!((d.for_unit("m").line(25.4e-6) - 2.0).abs() < 1e-9);
        assert!((d.for_unit("m/s^2").line(G) - 1.0).abs() < 1e-12);
        // in/s 0-pk from mm/s: 25.4 mm/s = 1 in/s.
        assert!((d.for_unit("mm/s").line(25.4) - 1.0).abs() < 1e-12);
        let d = DisplayUnits::parse("imperial, mm/s-rms").unwrap();
        assert_eq!(d.velocity.name, "mm/s");
        assert_eq!(d.displacement.name, "mil");
        let d = DisplayUnits::parse("um-pk,g").unwrap();
        assert_eq!(d.for_unit("g").line_unit(), "g 0-pk");
        assert!((d.for_unit("m").line(1e-6) - 1.0).abs() < 1e-12);
        // Unknown quantities pass through.
        let v = d.for_unit("V");
        assert_eq!((v.scale, v.line_unit()), (1.0, "V 0-pk".to_string()));
        assert_eq!(DisplayUnits::parse("si").unwrap(), DisplayUnits::SI);
    }

    #[test]
    fn bad_units_are_named() {
        let e = DisplayUnits::parse("um-pp,furlong").unwrap_err();
        assert!(e.contains("`furlong`") && e.contains("mil-pp"), "{e}");
        let e = DisplayUnits::parse("um-pp,imperial").unwrap_err();
        assert!(e.contains("must come first"), "{e}");
    }
}
