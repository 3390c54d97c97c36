//! Channel units: recognising what files write and converting physical
//! units to SI.
//!
//! Every importer reads a unit where its format has one (a CSV header
//! `x [g]` or units row, an LVM `Y_Unit_Label`, UFF record 9, TDMS
//! `unit_string`). [`apply`] then, for every format alike:
//! 1. multiplies every sample by `--scale` ([`ImportOptions::scale`]), a
//!    sensor sensitivity or calibration factor;
//! 2. takes the unit: `--unit` ([`ImportOptions::unit`]) fills channels
//!    the file leaves without one; with `--scale` it is the unit of the
//!    scaled values and replaces the file's (a sensitivity changes the
//!    quantity, e.g. V times g/V gives g);
//! 3. converts a recognised physical unit to SI ([`to_si`]): g to m/s^2,
//!    mm/s to m/s, mV to V, ... and records each conversion in the
//!    metadata (`unit conversion`). Unrecognised units are kept as written
//!    and the samples left unchanged.

use super::{ImportOptions, Imported, RecordingError};
use std::path::Path;

/// Standard acceleration of gravity, m/s^2 (3rd CGPM, 1901; exact).
pub const STANDARD_GRAVITY_M_PER_S2: f64 = 9.80665;
/// One inch, m (international inch, 1959; exact).
const INCH_M: f64 = 0.0254;

/// SI units this module converts to.
pub const M_PER_S2: &str = "m/s^2";
pub const M_PER_S: &str = "m/s";
pub const METRE: &str = "m";
pub const VOLT: &str = "V";

/// Normalises a unit as written: trimmed, lower case, superscript two and
/// `**2` as `^2`, `s2`/`s-2` endings as `/s^2`, `µ`/`μ` as `u`, spaces and
/// `.` removed (`m s^-2`, `m.s-2`).
fn normalise(unit: &str) -> String {
    let mut u: String = unit
        .trim()
        .to_lowercase()
        .replace(['µ', 'μ'], "u")
        .replace('²', "^2")
        .replace("**", "^")
        .chars()
        .filter(|c| !c.is_whitespace() && *c != '.' && *c != '*')
        .collect();
    for (from, to) in [
        ("s^-2", "/s^2"),
        ("s-2", "/s^2"),
        ("s^-1", "/s"),
        ("s-1", "/s"),
    ] {
        if let Some(stem) = u.strip_suffix(from) {
            if !stem.ends_with('/') && !stem.is_empty() {
                u = format!("{stem}{to}");
            }
        }
    }
    if let Some(stem) = u.strip_suffix("/s2") {
        u = format!("{stem}/s^2");
    }
    u
}

/// The SI unit and the factor that converts a value in `unit` to it, for
/// the physical units vibration files use; `None` when not recognised.
///
/// ```
/// use gearfault::recording::units::{to_si, STANDARD_GRAVITY_M_PER_S2};
/// assert_eq!(to_si("g"), Some(("m/s^2", STANDARD_GRAVITY_M_PER_S2)));
/// assert_eq!(to_si("mm/s"), Some(("m/s", 1e-3)));
/// assert_eq!(to_si("mV"), Some(("V", 1e-3)));
/// assert_eq!(to_si("counts"), None);
/// ```
pub fn to_si(unit: &str) -> Option<(&'static str, f64)> {
    Some(match normalise(unit).as_str() {
        "g" | "gn" | "g0" | "g's" | "gs" => (M_PER_S2, STANDARD_GRAVITY_M_PER_S2),
        "m/s^2" => (M_PER_S2, 1.0),
        "mm/s^2" => (M_PER_S2, 1e-3),
        "cm/s^2" => (M_PER_S2, 1e-2),
        "m/s" => (M_PER_S, 1.0),
        "mm/s" => (M_PER_S, 1e-3),
        "cm/s" => (M_PER_S, 1e-2),
        "um/s" => (M_PER_S, 1e-6),
        "in/s" | "ips" => (M_PER_S, INCH_M),
        "m" => (METRE, 1.0),
        "mm" => (METRE, 1e-3),
        "um" => (METRE, 1e-6),
        "v" => (VOLT, 1.0),
        "mv" => (VOLT, 1e-3),
        "uv" => (VOLT, 1e-6),
        _ => return None,
    })
}

/// Checks `--scale` is finite and non-zero (before anything is read).
///
/// # Errors
/// [`RecordingError::InvalidScale`].
pub(crate) fn check_scale(path: &Path, options: &ImportOptions) -> Result<(), RecordingError> {
    match options.scale {
        Some(f) if !(f.is_finite() && f != 0.0) => Err(RecordingError::InvalidScale {
            path: path.to_path_buf(),
            found: f,
        }),
        _ => Ok(()),
    }
}

/// Applies `--scale`, `--unit` and the SI conversion to every channel of
/// an imported recording (see the module docs).
///
/// # Errors
/// [`RecordingError::InvalidScale`] for a non-finite or zero `--scale`;
/// [`RecordingError::NonFiniteSample`] when scaling overflows a sample.
pub(crate) fn apply(
    path: &Path,
    imported: &mut Imported,
    options: &ImportOptions,
) -> Result<(), RecordingError> {
    check_scale(path, options)?;
    let declared = options
        .unit
        .as_deref()
        .map(str::trim)
        .filter(|u| !u.is_empty());
    let recording = &mut imported.recording;
    let mut notes = Vec::new();
    for c in &mut recording.channels {
        if let Some(f) = options.scale {
            for v in &mut c.samples {
                *v *= f;
            }
        }
        let unit = match (declared, c.unit.as_deref()) {
            (Some(d), Some(file)) if options.scale.is_none() => {
                if normalise(d) != normalise(file) {
                    notes.push(format!(
                        "{}: --unit {d} ignored, the file says {file} (give --scale to convert)",
                        c.name
                    ));
                }
                Some(file.to_string())
            }
            (Some(d), _) => Some(d.to_string()),
            (None, file) => file.map(str::to_string),
        };
        c.unit = match unit {
            Some(u) => match to_si(&u) {
                Some((si, factor)) => {
                    if factor != 1.0 {
                        for v in &mut c.samples {
                            *v *= factor;
                        }
                    }
                    if u != si {
                        notes.push(format!("{}: {u} -> {si} (x {factor})", c.name));
                    }
                    Some(si.to_string())
                }
                None => Some(u),
            },
            None => None,
        };
        if let Some(i) = c.samples.iter().position(|v| !v.is_finite()) {
            return Err(RecordingError::NonFiniteSample {
                path: path.to_path_buf(),
                channel: c.name.clone(),
                sample: i,
                found: c.samples[i],
            });
        }
    }
    recording.metadata.extend(
        notes
            .into_iter()
            .map(|n| ("unit conversion".to_string(), n)),
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spellings_normalise_to_one_unit() {
        for u in [
            "m/s^2", "m/s2", "m/s²", "m s^-2", "m.s-2", "M/S^2", "m/s**2",
        ] {
            assert_eq!(to_si(u), Some((M_PER_S2, 1.0)), "{u}");
        }
        assert_eq!(to_si(" G "), Some((M_PER_S2, STANDARD_GRAVITY_M_PER_S2)));
        assert_eq!(to_si("µm"), Some((METRE, 1e-6)));
        assert_eq!(to_si("in/s"), Some((M_PER_S, 0.0254)));
        assert_eq!(to_si("Pa"), None);
        assert_eq!(to_si("rpm"), None);
    }
}
