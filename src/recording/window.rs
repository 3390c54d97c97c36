//! Reading a window of a recording: `--start S --duration S`.
//!
//! The window holds samples `i0 .. i1` (end exclusive) with
//! `i0 = ceil(start_s * rate)` and `i1 = i0 + ceil(duration_s * rate)`,
//! where a product within [`INDEX_TOLERANCE`] of an integer counts as that
//! integer (so `--start 0.1` at 10 Hz is sample 1, not 2). A window that
//! reaches past the last sample is an error naming both sample indices:
//! never a shorter recording passed off as the one asked for. Plain CSV
//! files apply the window while parsing ([`super::csv`]); every other
//! format is cut after decoding ([`apply`]).

use super::{Imported, RecordingError};
use std::path::Path;

/// Relative tolerance for `seconds * rate` to count as an integer sample
/// index: a few f64 roundings of decimal seconds (ulp ~2.2e-16) with a
/// margin; far below one sample for any rate and duration gearfault sees.
pub const INDEX_TOLERANCE: f64 = 1e-9;

/// A validated window, in samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Window {
    /// First sample kept (0-based).
    pub start: usize,
    /// Samples kept, `None` for "to the end".
    pub len: Option<usize>,
}

fn to_index(seconds: f64, rate_hz: f64) -> f64 {
    let x = seconds * rate_hz;
    let r = x.round();
    if (x - r).abs() <= INDEX_TOLERANCE * x.abs().max(1.0) {
        r
    } else {
        x.ceil()
    }
}

/// The window `--start`/`--duration` ask for at `rate_hz`; `None` when
/// neither is given.
///
/// # Errors
/// [`RecordingError::InvalidWindow`] for a negative or non-finite start,
/// or a duration that is not positive and finite.
pub(crate) fn resolve(
    path: &Path,
    start_s: Option<f64>,
    duration_s: Option<f64>,
    rate_hz: f64,
) -> Result<Option<Window>, RecordingError> {
    if start_s.is_none() && duration_s.is_none() {
        return Ok(None);
    }
    let bad = |message: String| RecordingError::InvalidWindow {
        path: path.to_path_buf(),
        message,
    };
    let start_s = start_s.unwrap_or(0.0);
    if !(start_s.is_finite() && start_s >= 0.0) {
        return Err(bad(format!(
            "--start {start_s} s: expected a finite time of 0 s or more"
        )));
    }
    let start = to_index(start_s, rate_hz);
    let len = match duration_s {
        None => None,
        Some(d) if d.is_finite() && d > 0.0 => {
            let n = to_index(d, rate_hz).max(1.0);
            Some(n)
        }
        Some(d) => {
            return Err(bad(format!(
                "--duration {d} s: expected a finite duration above 0 s"
            )))
        }
    };
    let limit = usize::MAX as f64 / 2.0;
    if start >= limit || len.is_some_and(|n| n >= limit) {
        return Err(bad(format!(
            "--start {start_s} s / --duration {} s at {rate_hz} Hz: more samples than can be addressed",
            duration_s.unwrap_or(0.0)
        )));
    }
    Ok(Some(Window {
        start: start as usize,
        len: len.map(|n| n as usize),
    }))
}

/// Checks a window against a recording of `samples` samples and returns
/// the kept range.
///
/// # Errors
/// [`RecordingError::InvalidWindow`] naming the sample indices when the
/// window starts or ends past the last sample.
pub(crate) fn range(
    path: &Path,
    window: Window,
    samples: usize,
    rate_hz: f64,
) -> Result<std::ops::Range<usize>, RecordingError> {
    let bad = |message: String| RecordingError::InvalidWindow {
        path: path.to_path_buf(),
        message,
    };
    if window.start >= samples {
        return Err(bad(format!(
            "the window starts at sample {} ({} s) but the recording has samples 0..{} ({} s)",
            window.start,
            window.start as f64 / rate_hz,
            samples,
            samples as f64 / rate_hz
        )));
    }
    let end = match window.len {
        None => samples,
        Some(n) => window.start + n,
    };
    if end > samples {
        return Err(bad(format!(
            "the window ends at sample {end} ({} s) but the recording has samples 0..{samples} ({} s): expected --start + --duration within the recording",
            end as f64 / rate_hz,
            samples as f64 / rate_hz
        )));
    }
    Ok(window.start..end)
}

/// The metadata entry describing a window that was applied.
pub(crate) fn note(
    range: &std::ops::Range<usize>,
    samples: usize,
    rate_hz: f64,
) -> (String, String) {
    (
        "window".into(),
        format!(
            "samples {}..{} of {samples} ({} s to {} s); time 0 of the recording is sample {}",
            range.start,
            range.end,
            range.start as f64 / rate_hz,
            range.end as f64 / rate_hz,
            range.start
        ),
    )
}

/// Cuts a decoded recording to the window of `--start`/`--duration`.
///
/// # Errors
/// As [`resolve`] and [`range`].
pub(crate) fn apply(
    path: &Path,
    imported: &mut Imported,
    start_s: Option<f64>,
    duration_s: Option<f64>,
) -> Result<(), RecordingError> {
    let rec = &mut imported.recording;
    let Some(window) = resolve(path, start_s, duration_s, rec.sample_rate_hz)? else {
        return Ok(());
    };
    let n = rec.len_samples();
    let r = range(path, window, n, rec.sample_rate_hz)?;
    for c in &mut rec.channels {
        c.samples.truncate(r.end);
        c.samples.drain(..r.start);
        c.samples.shrink_to_fit();
    }
    rec.metadata.push(note(&r, n, rec.sample_rate_hz));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_seconds_land_on_the_intended_sample() {
        let p = Path::new("f");
        let w = resolve(p, Some(0.1), Some(0.3), 10.0).unwrap().unwrap();
        assert_eq!(
            w,
            Window {
                start: 1,
                len: Some(3)
            }
        );
        // Between samples: the first sample at or after the start.
        let w = resolve(p, Some(0.15), None, 10.0).unwrap().unwrap();
        assert_eq!(
            w,
            Window {
                start: 2,
                len: None
            }
        );
        assert_eq!(range(p, w, 10, 10.0).unwrap(), 2..10);
        assert!(resolve(p, Some(-1.0), None, 10.0).is_err());
        assert!(resolve(p, None, Some(0.0), 10.0).is_err());
        assert!(resolve(p, None, None, 10.0).unwrap().is_none());
    }

    #[test]
    fn out_of_range_names_the_samples() {
        let p = Path::new("f");
        let w = resolve(p, Some(0.5), Some(1.0), 10.0).unwrap().unwrap();
        let e = range(p, w, 12, 10.0).unwrap_err().to_string();
        assert!(
            e.contains("ends at sample 15") && e.contains("samples 0..12"),
            "{e}"
        );
        let w = resolve(p, Some(2.0), None, 10.0).unwrap().unwrap();
        let e = range(p, w, 12, 10.0).unwrap_err().to_string();
        assert!(e.contains("starts at sample 20"), "{e}");
    }
}
