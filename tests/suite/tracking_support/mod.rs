//! Signals with a known angle law for the order-tracking tests: mesh
//! harmonics of the seed bench (not the project's model), a phase-pulse
//! fault, white noise, seeded.
#![allow(dead_code)]

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;

/// Bench kinematics: stage mesh orders (cycles per input revolution).
pub const STAGE_ORDERS: [f64; 2] = [25.0, 25.0 * 45.0 / 60.0];
/// Intermediate shaft order (gear 3's shaft).
pub const INTERMEDIATE_ORDER: f64 = 25.0 / 60.0;
/// Output shaft order (gear 4's shaft).
pub const OUTPUT_ORDER: f64 = 25.0 / 60.0 * 45.0 / 60.0;
/// Teeth of gear 3.
pub const GEAR3_TEETH: f64 = 45.0;
/// Sample rate of the bench, Hz.
pub const FS_HZ: f64 = 512.0;

/// Input-shaft angle law with its analytic angle and speed.
#[derive(Debug, Clone, Copy)]
pub enum AngleLaw {
    /// Constant speed, r/min.
    Constant { rpm: f64 },
    /// Linear ramp from `from_rpm` at t = 0 to `to_rpm` at `duration_s`.
    Ramp {
        from_rpm: f64,
        to_rpm: f64,
        duration_s: f64,
    },
    /// `mean_rpm (1 + rel sin(2 pi freq_hz t))`.
    Wobble {
        mean_rpm: f64,
        rel: f64,
        freq_hz: f64,
    },
}

impl AngleLaw {
    /// Angle, revolutions, at `t` s.
    pub fn angle_rev(&self, t: f64) -> f64 {
        match *self {
            AngleLaw::Constant { rpm } => rpm / 60.0 * t,
            AngleLaw::Ramp {
                from_rpm,
                to_rpm,
                duration_s,
            } => (from_rpm * t + (to_rpm - from_rpm) * t * t / (2.0 * duration_s)) / 60.0,
            AngleLaw::Wobble {
                mean_rpm,
                rel,
                freq_hz,
            } => mean_rpm / 60.0 * (t + rel * (1.0 - (TAU * freq_hz * t).cos()) / (TAU * freq_hz)),
        }
    }

    /// Speed, r/min, at `t` s.
    pub fn speed_rpm(&self, t: f64) -> f64 {
        match *self {
            AngleLaw::Constant { rpm } => rpm,
            AngleLaw::Ramp {
                from_rpm,
                to_rpm,
                duration_s,
            } => from_rpm + (to_rpm - from_rpm) * t / duration_s,
            AngleLaw::Wobble {
                mean_rpm,
                rel,
                freq_hz,
            } => mean_rpm * (1.0 + rel * (TAU * freq_hz * t).sin()),
        }
    }
}

/// What to synthesise.
#[derive(Debug, Clone)]
pub struct Synth {
    pub law: AngleLaw,
    pub duration_s: f64,
    pub fs_hz: f64,
    /// White noise rms per axis (the stage-1 mesh fundamental has amplitude 1).
    pub noise_rms: f64,
    /// Peak of a gear-3 transmission-error pulse (one tooth of gear 3 per
    /// turn of the intermediate shaft), in mesh cycles of stage 2; 0: healthy.
    pub phase_pulse_cycles: f64,
    /// Depth of a gear-3 amplitude modulation of stage 2 (the same
    /// one-tooth raised cosine once per intermediate turn, peak gain
    /// `1 + am_depth`); 0: none.
    pub am_depth: f64,
    /// Eccentricity of gear 4: peak phase modulation of stage 2's mesh at
    /// the output shaft's rate, in stage-2 mesh cycles (stage 1 has no
    /// gear on that shaft and does not see it); 0: none.
    pub gear4_eccentricity_cycles: f64,
    /// Harmonics per stage.
    pub harmonics: usize,
    pub axes: usize,
    pub seed: u64,
}

impl Synth {
    pub fn new(law: AngleLaw, seed: u64) -> Self {
        Self {
            law,
            duration_s: 50.0,
            fs_hz: FS_HZ,
            noise_rms: 0.5,
            phase_pulse_cycles: 0.0,
            am_depth: 0.0,
            gear4_eccentricity_cycles: 0.0,
            harmonics: 4,
            axes: 3,
            seed,
        }
    }

    pub fn samples(&self) -> usize {
        (self.duration_s * self.fs_hz).round() as usize
    }

    /// Gear-3 pulse at input angle `theta` (rev): a raised cosine one
    /// tooth of gear 3 wide, once per intermediate turn, in stage-2 cycles.
    pub fn pulse(&self, theta: f64) -> f64 {
        if self.phase_pulse_cycles == 0.0 {
            return 0.0;
        }
        self.phase_pulse_cycles * Self::bump(theta)
    }

    /// The one-tooth raised cosine of gear 3 at input angle `theta` (rev),
    /// once per intermediate turn, peak 1.
    pub fn bump(theta: f64) -> f64 {
        let turn = (theta * INTERMEDIATE_ORDER).fract();
        let width = 1.0 / GEAR3_TEETH;
        if turn < width {
            0.5 * (1.0 - (TAU * turn / width).cos())
        } else {
            0.0
        }
    }

    /// The channels, one per axis.
    pub fn channels(&self) -> Vec<Vec<f64>> {
        let n = self.samples();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let noise = Normal::new(0.0, self.noise_rms.max(1e-300)).unwrap();
        (0..self.axes)
            .map(|c| {
                let gain = [1.0, 0.8, 0.3][c % 3];
                (0..n)
                    .map(|k| {
                        let t = k as f64 / self.fs_hz;
                        let theta = self.law.angle_rev(t);
                        let mut v = 0.0;
                        for (s, &o) in STAGE_ORDERS.iter().enumerate() {
                            let te = if s == 1 {
                                self.pulse(theta)
                                    + self.gear4_eccentricity_cycles
                                        * (TAU * OUTPUT_ORDER * theta).sin()
                            } else {
                                0.0
                            };
                            let am = if s == 1 && self.am_depth != 0.0 {
                                1.0 + self.am_depth * Self::bump(theta)
                            } else {
                                1.0
                            };
                            for h in 1..=self.harmonics {
                                let amp = am * gain * [1.0, 0.8][s] / h as f64;
                                let ph = 0.3 * (c + 1) as f64 + 0.7 * h as f64 + s as f64;
                                v += amp * (TAU * h as f64 * (o * theta + te) + ph).cos();
                            }
                        }
                        v + if self.noise_rms > 0.0 {
                            noise.sample(&mut rng)
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect()
    }
}

/// Relative rms error of a profile's speed against the law, at its instants.
pub fn speed_rel_rms(law: &AngleLaw, time_s: &[f64], speed_rpm: &[f64]) -> f64 {
    let s: f64 = time_s
        .iter()
        .zip(speed_rpm)
        .map(|(&t, &v)| ((v - law.speed_rpm(t)) / law.speed_rpm(t)).powi(2))
        .sum();
    (s / time_s.len() as f64).sqrt()
}
