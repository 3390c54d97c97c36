//! Time-synchronous averaging and gear condition indicators.
//!
//! Pipeline for one shaft: [`time_synchronous_average`] resamples every
//! complete revolution of the record onto a uniform angle grid and averages
//! them (no tachometer: the shaft speed is given or estimated elsewhere);
//! [`IndicatorEngine::decompose`] splits the average into the regular,
//! residual and difference signals by their shaft orders;
//! [`IndicatorEngine::indicators`] computes the indicators of
//! [`ConditionIndicators`].
//!
//! Signals, in shaft orders (harmonics of the shaft rate) of the average,
//! after Lebold, McClintic, Campbell, Byington and Maynard, "Review of
//! vibration analysis methods for gearbox diagnostics and prognostics",
//! Proc. 54th Meeting of the Society for Machinery Failure Prevention
//! Technology (MFPT), 2000, and Zakrajsek, Townsend and Decker, "An
//! analysis of gear fault detection methods as applied to pitting fatigue
//! failure data", NASA TM-105950, 1993:
//!
//! - *regular* signal: shaft orders `1..=k`, the mesh orders `h Z` of every
//!   gear on the shaft and their first-order sidebands `h Z +- 1`;
//! - *residual* signal: the average minus its mean, the shaft orders and
//!   the mesh harmonics (sidebands kept);
//! - *difference* signal: the average minus its mean and the regular signal.
//!
//! The mean (order 0) is in none of the three, since an accelerometer's
//! offset is not vibration. Nor are the orders at or above the record's
//! Nyquist order `fs / (2 fr)`: the record has nothing there, and what the
//! interpolation puts there is its own image. Orders are removed exactly by zeroing FFT bins
//! of the one-revolution average, which holds an integer number of periods
//! of every shaft order.

mod stats;
mod tsa;

pub use stats::{
    central_moment, crest_factor, kurtosis, mean, rms, standardized_moment, variance,
    RELATIVE_VARIANCE_FLOOR,
};
/// The interpolating cubic B-spline, shared with order tracking's resampling.
pub(crate) use tsa::CubicSpline;
pub use tsa::{
    time_synchronous_average, time_synchronous_average_profile, PreparedRecord, Tsa, TsaInfo,
    TsaOptions, DEFAULT_MIN_REVOLUTIONS, MAX_SAMPLES_PER_REVOLUTION,
};

use realfft::num_complex::Complex;
use serde::Serialize;

/// Errors of the averaging and the indicators.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IndicatorError {
    #[error("sample rate {sample_rate_hz} Hz: must be a positive finite number")]
    InvalidSampleRate { sample_rate_hz: f64 },
    #[error("sample {index} is {value}: the record must be finite")]
    NonFinite { index: usize, value: f64 },
    #[error(
        "shaft frequency {shaft_freq_hz} Hz out of range: must be positive and below \
         half the sample rate ({max_hz} Hz)"
    )]
    ShaftFrequencyOutOfRange { shaft_freq_hz: f64, max_hz: f64 },
    #[error(
        "record too short: it holds {available:.3} shaft revolutions, at least {minimum} \
         complete revolutions are needed for a time-synchronous average"
    )]
    TooFewRevolutions { available: f64, minimum: usize },
    #[error(
        "{requested} samples per revolution: {reason} (the record has {minimum} samples \
         per revolution)"
    )]
    InvalidSamplesPerRevolution {
        requested: usize,
        minimum: usize,
        reason: &'static str,
    },
    #[error("speed profile has {found} values, expected one per sample ({expected})")]
    SpeedProfileLength { expected: usize, found: usize },
    #[error("gear with {teeth} teeth: a gear needs at least one tooth")]
    InvalidGearTeeth { teeth: u32 },
    #[error(
        "mesh harmonic {harmonic} of the {mesh_order}-tooth gear is at shaft order {order}, \
         at or above the record's Nyquist order {nyquist_order:.2} (half the sample rate \
         over the shaft rate)"
    )]
    MeshOrderAboveNyquist {
        mesh_order: u32,
        harmonic: u32,
        order: u32,
        nyquist_order: f64,
    },
    #[error("{signal} signal has zero variance: the indicator is undefined")]
    ZeroVariance { signal: &'static str },
}

/// Default number of low shaft orders counted as regular (1x, 2x, 3x): they
/// carry unbalance, misalignment and eccentricity, not tooth damage.
/// Lebold et al. (2000) remove "the shaft frequency and its harmonics"
/// without a count; three is the usual choice in the cited NASA work.
pub const DEFAULT_SHAFT_HARMONICS: u32 = 3;

/// Default sideband orders around each mesh harmonic counted as regular:
/// the first-order sidebands of the definition of the difference signal
/// (Lebold et al. 2000).
pub const DEFAULT_SIDEBAND_ORDERS: u32 = 1;

/// Which shaft orders of the average belong to the gear mesh.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshOrders {
    /// Teeth of the gear of interest on this shaft (its mesh order; FM0 uses
    /// its mesh harmonics).
    pub gear_teeth: u32,
    /// Tooth counts of the other gears on the same shaft (e.g. the
    /// intermediate shaft's wheel of stage 1 when the pinion of stage 2 is
    /// of interest): their mesh harmonics and sidebands are regular too.
    /// Default empty.
    pub other_gear_teeth: Vec<u32>,
    /// Shaft orders `1..=shaft_harmonics` counted as regular (default
    /// [`DEFAULT_SHAFT_HARMONICS`]).
    pub shaft_harmonics: u32,
    /// Mesh harmonics `h = 1..=n` counted; `None` (default): every harmonic
    /// below the record's Nyquist order `fs / (2 fr)`.
    pub mesh_harmonics: Option<u32>,
    /// Sideband orders `h Z +- 1..=s` counted as regular (default
    /// [`DEFAULT_SIDEBAND_ORDERS`]).
    pub sideband_orders: u32,
}

impl MeshOrders {
    /// The defaults for a gear of `gear_teeth` teeth alone on its shaft.
    pub fn new(gear_teeth: u32) -> Self {
        Self {
            gear_teeth,
            other_gear_teeth: Vec::new(),
            shaft_harmonics: DEFAULT_SHAFT_HARMONICS,
            mesh_harmonics: None,
            sideband_orders: DEFAULT_SIDEBAND_ORDERS,
        }
    }

    /// The defaults for gear `gear_number` of `gearbox`, with the other
    /// gears on its shaft as further mesh orders; `None` for an unknown
    /// gear. Average the record at the rate of the shaft named
    /// `gearbox.gear(gear_number).shaft`.
    ///
    /// ```
    /// use gearfault::{gearbox::Gearbox, indicators::MeshOrders};
    /// let orders = MeshOrders::for_gear(&Gearbox::seed_bench(), 3).unwrap();
    /// assert_eq!(orders.gear_teeth, 45); // the middle-speed pinion
    /// assert_eq!(orders.other_gear_teeth, vec![60]); // its shaft's wheel
    /// ```
    pub fn for_gear(gearbox: &crate::gearbox::Gearbox, gear_number: u32) -> Option<Self> {
        let gear = gearbox.gear(gear_number)?;
        let mut orders = Self::new(gear.teeth);
        orders.other_gear_teeth = gearbox
            .gears
            .iter()
            .filter(|g| g.shaft == gear.shaft && g.number != gear_number)
            .map(|g| g.teeth)
            .collect();
        Some(orders)
    }
}

/// The three signals derived from an average, each one revolution long in
/// the units of the record.
#[derive(Debug, Clone, PartialEq)]
pub struct TsaComponents {
    /// Shaft orders `1..=k`, mesh harmonics, their sidebands.
    pub regular: Vec<f64>,
    /// Average minus mean, shaft orders and mesh harmonics.
    pub residual: Vec<f64>,
    /// Average minus mean and regular signal.
    pub difference: Vec<f64>,
    /// Amplitudes (units of the record, zero to peak) of the mesh harmonics
    /// `h = 1, 2, ...` of the gear of interest.
    pub mesh_amplitudes: Vec<f64>,
}

/// Condition indicators of one gear from one shaft's average.
///
/// Dimensionless unless stated. Moments are central with 1/N normalisation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConditionIndicators {
    /// The average they come from.
    pub tsa: TsaInfo,
    /// Teeth of the gear of interest.
    pub gear_teeth: u32,
    /// Mesh harmonics of that gear used (count).
    pub mesh_harmonics: u32,
    /// Rms of the average about its mean, units of the record.
    pub rms: f64,
    /// Peak-to-peak of the average, units of the record.
    pub peak_to_peak: f64,
    /// Peak |x - mean| over rms of the average; a sine reads sqrt(2).
    pub crest_factor: f64,
    /// Normalised fourth moment `m4 / m2^2` of the average (not excess: a
    /// Gaussian reads 3, a sine 1.5).
    pub kurtosis: f64,
    /// FM0 (Stewart 1977, as given by Zakrajsek et al. 1993): peak-to-peak
    /// of the average over the sum of the amplitudes of the gear's mesh
    /// harmonics. Grows with heavy wear and breakage.
    pub fm0: f64,
    /// FM4 (Stewart 1977): normalised fourth moment of the difference
    /// signal. About 3 for a healthy gear (Gaussian difference signal),
    /// larger for localised damage such as a broken tooth.
    pub fm4: f64,
    /// NA4 (Zakrajsek et al. 1993): fourth moment of the residual over the
    /// square of its variance averaged over the run ensemble (this record
    /// and the earlier ones of [`IndicatorEngine::indicators_with_history`]).
    /// For a single record it is the residual's normalised fourth moment.
    pub na4: f64,
    /// Records in NA4's variance average (1 for a single record).
    pub na4_records: usize,
    /// M6A (Martin 1989, as in Lebold et al. 2000):
    /// `N^2 sum (d - mean)^6 / (sum (d - mean)^2)^3` of the difference `d`;
    /// a Gaussian reads 15.
    pub m6a: f64,
    /// M8A (Martin 1989, as in Lebold et al. 2000):
    /// `N^3 sum (d - mean)^8 / (sum (d - mean)^2)^4`; a Gaussian reads 105.
    pub m8a: f64,
    /// Energy ratio (Swansson 1980, as in Lebold et al. 2000): rms of the
    /// difference over rms of the regular signal.
    pub energy_ratio: f64,
    /// Variance (1/N) of the residual, units of the record squared: keep it
    /// to pass as history to later records' NA4.
    pub residual_variance: f64,
}

/// Set-up for decompositions and indicators: FFT plans (made once per
/// averaging length and reused) and work buffers.
pub struct IndicatorEngine {
    /// Plans from the process's cache (`dsp::plans`): engines made per
    /// thread share the twiddle tables instead of each computing its own.
    planner: crate::dsp::plans::RealPlans,
    spectrum: Vec<Complex<f64>>,
    work: Vec<Complex<f64>>,
    input: Vec<f64>,
    scratch: Vec<Complex<f64>>,
    class: Vec<OrderClass>,
}

impl Default for IndicatorEngine {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for IndicatorEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IndicatorEngine").finish_non_exhaustive()
    }
}

/// What a shaft order of the average is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OrderClass {
    Mean,
    Shaft,
    Mesh,
    Sideband,
    Other,
    /// At or above the record's Nyquist order: only interpolation images.
    AboveNyquist,
}

impl IndicatorEngine {
    /// An engine with no plans yet.
    pub fn new() -> Self {
        Self {
            planner: crate::dsp::plans::RealPlans,
            spectrum: Vec::new(),
            work: Vec::new(),
            input: Vec::new(),
            scratch: Vec::new(),
            class: Vec::new(),
        }
    }

    /// Splits `tsa` into its regular, residual and difference signals.
    ///
    /// # Errors
    /// [`IndicatorError::InvalidGearTeeth`] for a zero tooth count,
    /// [`IndicatorError::MeshOrderAboveNyquist`] when the gear's mesh
    /// frequency (or a requested harmonic) is at or above half the sample
    /// rate.
    pub fn decompose(
        &mut self,
        tsa: &Tsa,
        mesh: &MeshOrders,
    ) -> Result<TsaComponents, IndicatorError> {
        let m = tsa.waveform.len();
        let bins = m / 2 + 1;
        let nyquist_order = tsa.info.sample_rate_hz / (2.0 * tsa.info.shaft_freq_hz);
        let harmonics = self.classify(m, mesh, nyquist_order)?;
        let forward = self.planner.plan_fft_forward(m);
        let inverse = self.planner.plan_fft_inverse(m);
        self.input.clear();
        self.input.extend_from_slice(&tsa.waveform);
        self.spectrum.resize(bins, Complex::default());
        self.work.resize(bins, Complex::default());
        let scratch_len = forward.get_scratch_len().max(inverse.get_scratch_len());
        self.scratch.resize(scratch_len, Complex::default());
        forward
            .process_with_scratch(&mut self.input, &mut self.spectrum, &mut self.scratch)
            .expect("buffer lengths come from the plan");

        let scale = 1.0 / m as f64;
        let mut out = [vec![0.0; m], vec![0.0; m], vec![0.0; m]];
        let keeps: [fn(OrderClass) -> bool; 3] = [
            |c| {
                matches!(
                    c,
                    OrderClass::Shaft | OrderClass::Mesh | OrderClass::Sideband
                )
            },
            |c| matches!(c, OrderClass::Sideband | OrderClass::Other),
            |c| matches!(c, OrderClass::Other),
        ];
        for (signal, keep) in out.iter_mut().zip(keeps) {
            for ((w, s), c) in self.work.iter_mut().zip(&self.spectrum).zip(&self.class) {
                *w = if keep(*c) {
                    *s * scale
                } else {
                    Complex::default()
                };
            }
            // DC and Nyquist bins of a real signal are real.
            self.work[0].im = 0.0;
            self.work[bins - 1].im = 0.0;
            inverse
                .process_with_scratch(&mut self.work, signal, &mut self.scratch)
                .expect("buffer lengths come from the plan");
        }
        let z = mesh.gear_teeth as usize;
        let mesh_amplitudes = (1..=harmonics as usize)
            .map(|h| {
                let k = h * z;
                let one_sided = if k == m / 2 { 1.0 } else { 2.0 };
                one_sided * self.spectrum[k].norm() * scale
            })
            .collect();
        let [regular, residual, difference] = out;
        Ok(TsaComponents {
            regular,
            residual,
            difference,
            mesh_amplitudes,
        })
    }

    /// Condition indicators of the gear `mesh.gear_teeth` from one record's
    /// average `tsa` (NA4 from this record alone).
    ///
    /// # Errors
    /// As [`IndicatorEngine::decompose`], and [`IndicatorError::ZeroVariance`]
    /// when the average, its residual or difference signal, its regular
    /// signal or its mesh harmonics are (numerically) zero.
    pub fn indicators(
        &mut self,
        tsa: &Tsa,
        mesh: &MeshOrders,
    ) -> Result<ConditionIndicators, IndicatorError> {
        self.indicators_with_history(tsa, mesh, &[])
    }

    /// As [`IndicatorEngine::indicators`], with NA4 normalised by the
    /// residual variance averaged over `previous_residual_variances` (the
    /// [`ConditionIndicators::residual_variance`] of earlier records of the
    /// same gear, same averaging length) and this record: Zakrajsek et al.
    /// (1993)'s run-ensemble NA4, which keeps growing as damage spreads
    /// where the single-record kurtosis would settle back to 3.
    ///
    /// # Errors
    /// As [`IndicatorEngine::indicators`]; a non-positive or non-finite
    /// history variance gives [`IndicatorError::ZeroVariance`].
    pub fn indicators_with_history(
        &mut self,
        tsa: &Tsa,
        mesh: &MeshOrders,
        previous_residual_variances: &[f64],
    ) -> Result<ConditionIndicators, IndicatorError> {
        let parts = self.decompose(tsa, mesh)?;
        indicators_from_parts(tsa, mesh, &parts, previous_residual_variances)
    }

    /// [`IndicatorEngine::indicators`] and the decomposition they come
    /// from (one decomposition where calling both would make two).
    ///
    /// # Errors
    /// As [`IndicatorEngine::indicators`].
    pub fn indicators_and_parts(
        &mut self,
        tsa: &Tsa,
        mesh: &MeshOrders,
    ) -> Result<(ConditionIndicators, TsaComponents), IndicatorError> {
        let parts = self.decompose(tsa, mesh)?;
        let ind = indicators_from_parts(tsa, mesh, &parts, &[])?;
        Ok((ind, parts))
    }

    /// Classifies the orders `0..=m/2`; returns the number of mesh
    /// harmonics of the gear of interest.
    fn classify(
        &mut self,
        m: usize,
        mesh: &MeshOrders,
        nyquist_order: f64,
    ) -> Result<u32, IndicatorError> {
        let max_order = m / 2;
        self.class.clear();
        self.class.resize(max_order + 1, OrderClass::Other);
        self.class[0] = OrderClass::Mean;
        for k in (nyquist_order.ceil() as usize).min(max_order + 1)..=max_order {
            self.class[k] = OrderClass::AboveNyquist;
        }
        let mut harmonics_of_interest = 0;
        let gears = std::iter::once(mesh.gear_teeth).chain(mesh.other_gear_teeth.iter().copied());
        for (g, teeth) in gears.enumerate() {
            if teeth == 0 {
                return Err(IndicatorError::InvalidGearTeeth { teeth });
            }
            let below_nyquist = ((nyquist_order / teeth as f64).ceil() as u32).saturating_sub(1);
            let harmonics = match mesh.mesh_harmonics {
                None => below_nyquist,
                Some(h) => h,
            };
            let last = harmonics.max(1);
            if (last as f64) * (teeth as f64) >= nyquist_order {
                return Err(IndicatorError::MeshOrderAboveNyquist {
                    mesh_order: teeth,
                    harmonic: last,
                    order: last.saturating_mul(teeth),
                    nyquist_order,
                });
            }
            if g == 0 {
                harmonics_of_interest = harmonics;
            }
            for h in 1..=harmonics as usize {
                let k = h * teeth as usize;
                self.class[k] = OrderClass::Mesh;
                for s in 1..=mesh.sideband_orders as usize {
                    for side in [k.wrapping_sub(s), k + s] {
                        if side >= 1 && side <= max_order && self.class[side] == OrderClass::Other {
                            self.class[side] = OrderClass::Sideband;
                        }
                    }
                }
            }
        }
        for k in 1..=(mesh.shaft_harmonics as usize).min(max_order) {
            if matches!(self.class[k], OrderClass::Other | OrderClass::Sideband) {
                self.class[k] = OrderClass::Shaft;
            }
        }
        Ok(harmonics_of_interest)
    }
}

/// The indicators of `tsa` from its decomposition `parts`.
fn indicators_from_parts(
    tsa: &Tsa,
    mesh: &MeshOrders,
    parts: &TsaComponents,
    previous_residual_variances: &[f64],
) -> Result<ConditionIndicators, IndicatorError> {
    let x = &tsa.waveform;
    // Relative to the mean square: a constant record comes out of the
    // spline with round-off ripple only.
    let tsa_variance =
        stats::checked_relative_variance(x, rms(x).powi(2), "time-synchronous average")?;
    let rms_tsa = tsa_variance.sqrt();
    let mean_tsa = mean(x);
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let peak = (hi - mean_tsa).max(mean_tsa - lo);
    let mesh_sum: f64 = parts.mesh_amplitudes.iter().sum();
    if mesh_sum <= RELATIVE_VARIANCE_FLOOR.sqrt() * rms_tsa {
        return Err(IndicatorError::ZeroVariance {
            signal: "mesh-harmonic",
        });
    }
    let d = &parts.difference;
    let d_variance = stats::checked_relative_variance(d, tsa_variance, "difference")?;
    let regular_rms = rms(&parts.regular);
    if regular_rms.powi(2) <= RELATIVE_VARIANCE_FLOOR * tsa_variance {
        return Err(IndicatorError::ZeroVariance { signal: "regular" });
    }
    let residual_variance =
        stats::checked_relative_variance(&parts.residual, tsa_variance, "residual")?;
    let na4 = na4(&parts.residual, previous_residual_variances)?;
    Ok(ConditionIndicators {
        tsa: tsa.info.clone(),
        gear_teeth: mesh.gear_teeth,
        mesh_harmonics: parts.mesh_amplitudes.len() as u32,
        rms: rms_tsa,
        peak_to_peak: hi - lo,
        crest_factor: peak / rms_tsa,
        kurtosis: central_moment(x, 4) / tsa_variance.powi(2),
        fm0: (hi - lo) / mesh_sum,
        fm4: central_moment(d, 4) / d_variance.powi(2),
        na4,
        na4_records: previous_residual_variances.len() + 1,
        m6a: central_moment(d, 6) / d_variance.powi(3),
        m8a: central_moment(d, 8) / d_variance.powi(4),
        energy_ratio: rms(d) / regular_rms,
        residual_variance,
    })
}

/// NA4 of a residual signal (dimensionless) with the run-ensemble
/// normalisation of Zakrajsek et al. (1993):
/// `NA4 = m4(r) / (mean_j var_j)^2`, the mean over the earlier records'
/// residual variances `previous_residual_variances` (units squared, 1/N) and
/// this record's. Zakrajsek writes it with sums,
/// `N sum (r - mean)^4 / ((1/M) sum_j sum_i (r_ij - mean_j)^2)^2`, which is
/// the same for records of equal length N. With no history it is the
/// residual's normalised fourth moment.
///
/// # Errors
/// [`IndicatorError::ZeroVariance`] for a constant residual or a history
/// variance that is not positive and finite.
pub fn na4(residual: &[f64], previous_residual_variances: &[f64]) -> Result<f64, IndicatorError> {
    let current = stats::checked_variance(residual, "residual")?;
    if previous_residual_variances
        .iter()
        .any(|v| !(v.is_finite() && *v > 0.0))
    {
        return Err(IndicatorError::ZeroVariance {
            signal: "residual (history)",
        });
    }
    let records = previous_residual_variances.len() + 1;
    let mean_variance =
        (current + previous_residual_variances.iter().sum::<f64>()) / records as f64;
    Ok(central_moment(residual, 4) / mean_variance.powi(2))
}

/// Averages `samples` for a shaft at `shaft_freq_hz` and computes the
/// indicators of the gear `mesh.gear_teeth` on it, with a fresh engine.
/// For many records keep one [`IndicatorEngine`] instead.
///
/// # Errors
/// As [`time_synchronous_average`] and [`IndicatorEngine::indicators`].
pub fn condition_indicators(
    samples: &[f64],
    sample_rate_hz: f64,
    shaft_freq_hz: f64,
    options: &TsaOptions,
    mesh: &MeshOrders,
) -> Result<ConditionIndicators, IndicatorError> {
    let tsa = time_synchronous_average(samples, sample_rate_hz, shaft_freq_hz, options)?;
    IndicatorEngine::new().indicators(&tsa, mesh)
}
