//! Angular resampling: every channel at the instants the input shaft
//! reaches a uniform angle grid.
//!
//! The grid has as many points as the record, from the angle at the first
//! sample to the angle at the last, so the result is an equivalent
//! constant-speed recording at the original sample rate whose speed is the
//! profile's mean (total angle over duration). The instant of each grid
//! angle is the linear inversion of the per-sample angle (the angle is
//! smooth at the sample scale: exact for a constant speed), and each
//! channel, interpolated band-limited onto a grid
//! [`RESAMPLE_UPSAMPLE_FACTOR`] times finer, is read there with the cubic
//! B-spline of [`crate::indicators`] (its accuracy: that module's docs;
//! 1.3e-5 of the amplitude at fs/35 of the finer grid).

use super::{SpeedProfile, TrackingError};
use crate::indicators::CubicSpline;
use crate::recording::{Channel, Recording};

/// The channels are interpolated band-limited onto a grid this many times
/// finer before the cubic spline reads them. The spline alone is accurate
/// at low frequencies (1.3e-5 of the amplitude at fs/35) but its error
/// grows as f^4, to a few per cent at fs/4 and order one near Nyquist, and
/// it depends on where between samples a point falls: as the grid slips
/// against the samples it modulates the upper band's amplitude. Measured
/// on the independent generator with a 1 % wobble, the envelope chose
/// 232-256 Hz and read those modulation lines (14-17 dB) at shaft rates in
/// four of seven false alarms. Four times finer, the spline's error at
/// 0.9 x Nyquist is 3e-3 (the f^4 law from fs/35), below any envelope line.
pub const RESAMPLE_UPSAMPLE_FACTOR: usize = 4;

/// Fractional sample positions where `angle_rev` (increasing) reaches the
/// uniform grid of `angle_rev.len()` points over its span.
pub fn grid_positions(angle_rev: &[f64]) -> Vec<f64> {
    let n = angle_rev.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let (a0, a1) = (angle_rev[0], angle_rev[n - 1]);
    let step = (a1 - a0) / (n - 1) as f64;
    let mut out = Vec::with_capacity(n);
    let mut k = 0usize;
    for j in 0..n {
        let target = a0 + j as f64 * step;
        while k + 2 < n && angle_rev[k + 1] <= target {
            k += 1;
        }
        let span = angle_rev[k + 1] - angle_rev[k];
        let u = if span > 0.0 {
            k as f64 + ((target - angle_rev[k]) / span).clamp(0.0, 1.0)
        } else {
            k as f64
        };
        out.push(u.min((n - 1) as f64));
    }
    out
}

/// Resamples `channels` (each as long as the profile) to the profile's
/// uniform angle grid (module docs).
///
/// # Errors
/// [`TrackingError::ProfileLength`] when a channel's length differs from
/// the profile's.
pub fn resample_channels<S: AsRef<[f64]>>(
    channels: &[S],
    profile: &SpeedProfile,
    source_name: &str,
) -> Result<Vec<Vec<f64>>, TrackingError> {
    let n = profile.angle_rev.len();
    if let Some(c) = channels.iter().find(|c| c.as_ref().len() != n) {
        return Err(TrackingError::ProfileLength {
            source_name: source_name.to_string(),
            found: n,
            expected: c.as_ref().len(),
        });
    }
    let positions = grid_positions(&profile.angle_rev);
    if n < 8
        || channels
            .iter()
            .any(|c| c.as_ref().iter().any(|v| !v.is_finite()))
    {
        return Ok(channels
            .iter()
            .map(|c| {
                let spline = CubicSpline::new(c.as_ref());
                positions.iter().map(|&u| spline.eval(u)).collect()
            })
            .collect());
    }
    let k = RESAMPLE_UPSAMPLE_FACTOR;
    let upsampler = crate::dsp::BandLimitedUpsampler::new(n, k);
    Ok(channels
        .iter()
        .map(|c| {
            let fine = upsampler.upsample(c.as_ref());
            let spline = CubicSpline::new(&fine);
            let mut out = Vec::with_capacity(n);
            out.extend(positions.iter().map(|&u| spline.eval(u * k as f64)));
            out
        })
        .collect())
}

/// [`resample_channels`] of a whole recording: same names, units, rate,
/// source and metadata.
///
/// # Errors
/// As [`resample_channels`].
pub fn resample_recording(
    recording: &Recording,
    profile: &SpeedProfile,
) -> Result<Recording, TrackingError> {
    let samples: Vec<&[f64]> = recording
        .channels
        .iter()
        .map(|c| c.samples.as_slice())
        .collect();
    let resampled = resample_channels(&samples, profile, &recording.source)?;
    Ok(Recording {
        sample_rate_hz: recording.sample_rate_hz,
        channels: recording
            .channels
            .iter()
            .zip(resampled)
            .map(|(c, samples)| Channel {
                name: c.name.clone(),
                unit: c.unit.clone(),
                samples,
            })
            .collect(),
        source: recording.source.clone(),
        metadata: recording.metadata.clone(),
    })
}
