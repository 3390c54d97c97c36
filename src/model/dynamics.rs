//! Equations of motion of the two-stage torsional model (MODEL.md sections
//! 2-4) in SI units and in the paper's dimensionless form.

use super::integrator::{OdeSystem, Tolerances};
use super::params::ModelParams;
use super::ModelError;
use std::f64::consts::{FRAC_PI_2, PI};

/// Contact state of one mesh, from the relative displacement x and the half
/// clearance b.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ContactState {
    /// x > b: the drive flanks touch.
    InContact,
    /// |x| <= b: the teeth fly free inside the backlash.
    Separated,
    /// x < -b: the back flanks touch (back-side impact).
    BackSide,
}

impl ContactState {
    /// Classifies x against the half clearance b (both in the same unit).
    pub fn of(x: f64, b: f64) -> Self {
        if x > b {
            Self::InContact
        } else if x < -b {
            Self::BackSide
        } else {
            Self::Separated
        }
    }

    /// Short name for files: `contact`, `separated`, `backside`.
    pub fn name(self) -> &'static str {
        match self {
            Self::InContact => "contact",
            Self::Separated => "separated",
            Self::BackSide => "backside",
        }
    }
}

/// The backlash dead zone f(x, b) of MODEL.md section 2.
#[inline]
pub fn dead_zone(x: f64, b: f64) -> f64 {
    if x > b {
        x - b
    } else if x < -b {
        x + b
    } else {
        0.0
    }
}

/// Slope of [`dead_zone`] in x: 1 in contact, 0 inside the clearance
/// (the derivative at x = +-b is taken as 0).
#[inline]
pub fn dead_zone_slope(x: f64, b: f64) -> f64 {
    if x.abs() > b {
        1.0
    } else {
        0.0
    }
}

/// Shape of the time-varying mesh stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StiffnessShape {
    /// k(t) = k (1 + eps sin(wm t + phik)): paper eq. 7.
    #[default]
    FirstHarmonic,
    /// The single/double-tooth rectangular wave (double contact for the
    /// fraction contact_ratio - 1 of each mesh period) by its first
    /// `harmonics` Fourier terms, scaled so its first harmonic is
    /// eps sin(wm t + phik): with one harmonic it equals `FirstHarmonic`.
    RectangularWave {
        /// Number of Fourier harmonics (>= 1).
        harmonics: usize,
    },
}

/// Largest number of Fourier harmonics of the rectangular stiffness.
pub const MAX_STIFFNESS_HARMONICS: usize = 64;

/// A rectangular pulse train: on during
/// `[start + n period, start + n period + width)` for every integer n. Edges are computed by one formula in
/// [`PulseTrain::is_on`] and [`PulseTrain::next_edge`], so an integrator
/// stepping onto an edge time sees the right side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseTrain {
    /// Repetition period (time units of the caller).
    pub period: f64,
    /// Pulse width, < period.
    pub width: f64,
    /// Start of the pulse of cycle 0.
    pub start: f64,
}

impl PulseTrain {
    fn cycle_start(&self, n: f64) -> f64 {
        self.start + n * self.period
    }

    /// Index n of the cycle containing t: cycle_start(n) <= t < cycle_start(n+1).
    fn cycle(&self, t: f64) -> f64 {
        let mut n = ((t - self.start) / self.period).floor();
        if self.cycle_start(n + 1.0) <= t {
            n += 1.0;
        } else if self.cycle_start(n) > t {
            n -= 1.0;
        }
        n
    }

    /// Whether the pulse is on at t (right-continuous).
    pub fn is_on(&self, t: f64) -> bool {
        let n = self.cycle(t);
        t < self.cycle_start(n) + self.width
    }

    /// The first edge strictly after t.
    pub fn next_edge(&self, t: f64) -> f64 {
        let n = self.cycle(t);
        let fall = self.cycle_start(n) + self.width;
        if fall > t {
            fall
        } else {
            self.cycle_start(n + 1.0)
        }
    }
}

/// A broken tooth on one gear (MODEL.md section 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToothFault {
    /// Number of the faulty gear as the gearbox file names it (3 on the
    /// seed bench: the middle-speed pinion).
    pub gear: u32,
    /// Fault degree alpha: fraction of the stage's mean stiffness lost
    /// while the broken tooth meshes (dimensionless, 0 = healthy, < 1).
    pub degree: f64,
    /// Start of the first pulse, in mesh periods of the faulty gear's stage
    /// (dimensionless, default 0: pulse on [0, T) mod Z T).
    pub start_mesh_periods: f64,
}

impl ToothFault {
    /// A fault of degree `degree` on gear `gear`, first pulse at t = 0.
    pub fn new(gear: u32, degree: f64) -> Self {
        Self {
            gear,
            degree,
            start_mesh_periods: 0.0,
        }
    }
}

/// The fault as the equations see it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ActiveFault {
    stage: usize,
    /// alpha k of the faulty stage, N/m.
    stiffness_drop_n_per_m: f64,
    pulse: PulseTrain,
}

/// The two-stage torsional gear model at one operating point, with an
/// optional tooth fault: an [`OdeSystem<4>`] in SI units with state
/// `[x1 (m), dx1/dt (m/s), x2 (m), dx2/dt (m/s)]` and time in seconds.
///
/// ```
/// use gearfault::gearbox::Gearbox;
/// use gearfault::model::{GearModel, ModelParams, Speed};
/// let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
/// let m = GearModel::new(p, Speed::Omega1(0.31), None).unwrap();
/// assert!((m.input_speed_rpm() - 571.0).abs() < 1.0);
/// let y0 = m.static_equilibrium();
/// let f = m.mesh_forces_n(0.0, &y0);
/// assert!((f[0] - 1.70 / 0.025).abs() < 1e-9); // F12 = Tin / r1
/// ```
#[derive(Debug, Clone)]
pub struct GearModel {
    params: ModelParams,
    input_speed_rpm: f64,
    shape: StiffnessShape,
    fault: Option<ToothFault>,
    active_fault: Option<ActiveFault>,
    /// Mesh angular frequencies wm1, wm2, rad/s.
    mesh_rad_per_s: [f64; 2],
    /// 1/me1, 1/me2, 1/me3, 1/kg.
    inv_mass: [f64; 3],
    /// Constant accelerations r1 Tin / J1 and r4 Tout / J4, m/s^2.
    load_m_per_s2: [f64; 2],
    /// er wm^2 per stage, m/s^2.
    error_accel_m_per_s2: [f64; 2],
    /// Rectangular-wave Fourier weights per stage (empty for the harmonic).
    rect_weights: [Vec<f64>; 2],
    /// Smallest k(t) / k over a mesh period per stage (dimensionless), without the fault.
    min_relative_stiffness: [f64; 2],
    /// [sin, cos] of the stiffness phases phik, per stage: the right-hand
    /// side expands sin(wm t + phi) so it needs one sin_cos per stage.
    stiffness_phase_sc: [[f64; 2]; 2],
    /// [sin, cos] of the mesh-error phases phie, per stage.
    error_phase_sc: [[f64; 2]; 2],
}

/// The first-harmonic right-hand side's coefficients, SI units, as
/// [`GearModel::lane_coefficients`] exports them (same names as the
/// model's fields).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LaneCoefficients {
    pub mesh_rad_per_s: [f64; 2],
    pub mean_stiffness: [f64; 2],
    pub stiffness_variation: [f64; 2],
    pub stiffness_phase_sc: [[f64; 2]; 2],
    pub error_phase_sc: [[f64; 2]; 2],
    pub error_accel: [f64; 2],
    pub half_backlash: [f64; 2],
    pub damping: [f64; 2],
    pub inv_mass: [f64; 3],
    pub load: [f64; 2],
    /// alpha k on the faulty stage, 0 on the other (and when healthy), N/m.
    pub fault_drop: [f64; 2],
    pub pulse: Option<PulseTrain>,
}

/// Operating speed: input shaft speed or the paper's Omega1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// Input shaft speed, r/min.
    InputRpm(f64),
    /// Omega1 = wm1 / w_h (dimensionless).
    Omega1(f64),
}

impl GearModel {
    /// The model with the first-harmonic stiffness.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for invalid parameters, a non-positive
    /// speed, a fault degree outside [0, 1); [`ModelError::Gearbox`] for a
    /// fault on a gear the model does not have.
    pub fn new(
        params: ModelParams,
        speed: Speed,
        fault: Option<ToothFault>,
    ) -> Result<Self, ModelError> {
        params.validate()?;
        let input_speed_rpm = match speed {
            Speed::InputRpm(n) => n,
            Speed::Omega1(w) => params.input_speed_rpm_for_omega1(w),
        };
        if !(input_speed_rpm.is_finite() && input_speed_rpm > 0.0) {
            return Err(ModelError::Parameter {
                name: "input_speed_rpm",
                value: input_speed_rpm,
                expected: "> 0",
            });
        }
        let ws1 = crate::gearbox::rpm_to_rad_per_s(input_speed_rpm);
        let z = params.teeth.map(f64::from);
        let ws2 = ws1 * z[0] / z[1];
        let mesh_rad_per_s = [z[0] * ws1, z[2] * ws2];
        let [me1, me2, me3] = params.equivalent_masses_kg();
        let [j1, _, _, j4] = params.inertia_kg_m2;
        let [r1, _, _, r4] = params.pitch_radius_m;
        let load_m_per_s2 = [
            r1 * params.input_torque_n_m / j1,
            r4 * params.output_torque_n_m() / j4,
        ];
        let error_accel_m_per_s2 =
            [0, 1].map(|s| params.stages[s].mesh_error_amplitude_m * mesh_rad_per_s[s].powi(2));
        let sc = |phi: f64| {
            let (a, b) = phi.sin_cos();
            [a, b]
        };
        let stiffness_phase_sc = [0, 1].map(|s| sc(params.stages[s].stiffness_phase_rad));
        let error_phase_sc = [0, 1].map(|s| sc(params.stages[s].mesh_error_phase_rad));
        let min_relative_stiffness = [0, 1].map(|s| 1.0 - params.stages[s].stiffness_variation);
        let mut model = Self {
            params,
            input_speed_rpm,
            shape: StiffnessShape::FirstHarmonic,
            fault: None,
            active_fault: None,
            mesh_rad_per_s,
            inv_mass: [1.0 / me1, 1.0 / me2, 1.0 / me3],
            load_m_per_s2,
            error_accel_m_per_s2,
            rect_weights: [Vec::new(), Vec::new()],
            min_relative_stiffness,
            stiffness_phase_sc,
            error_phase_sc,
        };
        model.set_fault(fault)?;
        Ok(model)
    }

    /// Sets or clears the tooth fault. A degree of 0 is the healthy model
    /// (no pulse, no discontinuities).
    ///
    /// # Errors
    /// As [`GearModel::new`].
    pub fn set_fault(&mut self, fault: Option<ToothFault>) -> Result<(), ModelError> {
        self.fault = fault;
        self.active_fault = None;
        let Some(f) = fault else { return Ok(()) };
        if !(f.degree.is_finite() && (0.0..1.0).contains(&f.degree)) {
            return Err(ModelError::Parameter {
                name: "fault_degree",
                value: f.degree,
                expected: "in [0, 1)",
            });
        }
        if !f.start_mesh_periods.is_finite() {
            return Err(ModelError::Parameter {
                name: "fault start_mesh_periods",
                value: f.start_mesh_periods,
                expected: "finite",
            });
        }
        let Some(index) = self.params.gear_numbers.iter().position(|&n| n == f.gear) else {
            return Err(ModelError::Gearbox {
                message: format!(
                    "fault on gear {}: the model's gears are {:?}",
                    f.gear, self.params.gear_numbers
                ),
            });
        };
        if f.degree == 0.0 {
            return Ok(());
        }
        let stage = index / 2;
        if f.degree >= self.min_relative_stiffness[stage] {
            return Err(ModelError::Parameter {
                name: "fault_degree",
                value: f.degree,
                expected: "below the smallest relative mesh stiffness of the faulty stage (the stiffness would turn negative during the pulse)",
            });
        }
        let mesh_period_s = self.mesh_period_s(stage);
        self.active_fault = Some(ActiveFault {
            stage,
            stiffness_drop_n_per_m: f.degree * self.params.stages[stage].mean_stiffness_n_per_m,
            pulse: PulseTrain {
                period: self.params.teeth[index] as f64 * mesh_period_s,
                width: mesh_period_s,
                start: f.start_mesh_periods * mesh_period_s,
            },
        });
        Ok(())
    }

    /// Switches the stiffness shape.
    ///
    /// # Errors
    /// [`ModelError::Parameter`] for 0 or more than
    /// [`MAX_STIFFNESS_HARMONICS`] harmonics, a contact ratio outside (1, 2),
    /// or a stiffness that would become non-positive.
    pub fn with_stiffness_shape(mut self, shape: StiffnessShape) -> Result<Self, ModelError> {
        self.shape = shape;
        self.rect_weights = [Vec::new(), Vec::new()];
        if let StiffnessShape::RectangularWave { harmonics } = shape {
            if harmonics == 0 || harmonics > MAX_STIFFNESS_HARMONICS {
                return Err(ModelError::Parameter {
                    name: "stiffness harmonics",
                    value: harmonics as f64,
                    expected: "in 1..=64",
                });
            }
            for s in 0..2 {
                let cr = self.params.stages[s].contact_ratio;
                if !(cr > 1.0 && cr < 2.0) {
                    return Err(ModelError::Parameter {
                        name: "contact_ratio",
                        value: cr,
                        expected: "in (1, 2) for the rectangular-wave stiffness",
                    });
                }
                // Fourier series of the double-contact indicator (fraction
                // d = cr - 1), zero mean, divided by its first-harmonic
                // amplitude (2/pi) sin(pi d): weight of harmonic n is
                // sin(n pi d) / (n sin(pi d)).
                let d = cr - 1.0;
                self.rect_weights[s] = (1..=harmonics)
                    .map(|n| (n as f64 * PI * d).sin() / (n as f64 * (PI * d).sin()))
                    .collect();
            }
            // The truncated wave must keep the stiffness positive: sample
            // the relative stiffness 1 + eps w over one mesh period.
            const SAMPLES_PER_MESH_PERIOD: usize = 4096;
            for s in 0..2 {
                let eps = self.params.stages[s].stiffness_variation;
                let min_w = (0..SAMPLES_PER_MESH_PERIOD)
                    .map(|i| {
                        let theta = 2.0 * PI * i as f64 / SAMPLES_PER_MESH_PERIOD as f64;
                        cosine_series(&self.rect_weights[s], theta)
                    })
                    .fold(f64::INFINITY, f64::min);
                self.min_relative_stiffness[s] = 1.0 + eps * min_w;
                if self.min_relative_stiffness[s] <= 0.0 {
                    return Err(ModelError::Parameter {
                        name: "stiffness_variation",
                        value: eps,
                        expected: "small enough that the rectangular-wave stiffness stays positive",
                    });
                }
            }
        } else {
            self.min_relative_stiffness =
                [0, 1].map(|s| 1.0 - self.params.stages[s].stiffness_variation);
        }
        // Re-check the fault against the new smallest stiffness.
        self.set_fault(self.fault)?;
        Ok(self)
    }

    /// The parameters.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    /// The fault as given (also when its degree is 0).
    pub fn fault(&self) -> Option<ToothFault> {
        self.fault
    }

    /// Stage (0 or 1) the fault pulse acts on, when there is an active fault.
    pub fn fault_stage(&self) -> Option<usize> {
        self.active_fault.map(|f| f.stage)
    }

    /// The fault pulse train in seconds, when there is an active fault.
    pub fn fault_pulse(&self) -> Option<PulseTrain> {
        self.active_fault.map(|f| f.pulse)
    }

    /// Stiffness shape in use.
    pub fn stiffness_shape(&self) -> StiffnessShape {
        self.shape
    }

    /// Input shaft speed, r/min.
    pub fn input_speed_rpm(&self) -> f64 {
        self.input_speed_rpm
    }

    /// Omega1 = wm1 / w_h (dimensionless).
    pub fn omega1(&self) -> f64 {
        self.mesh_rad_per_s[0] / self.time_scale_rad_per_s()
    }

    /// w_h = sqrt(k12 / me1), rad/s.
    pub fn time_scale_rad_per_s(&self) -> f64 {
        self.params.time_scale_rad_per_s()
    }

    /// Mesh angular frequency of a stage (0 or 1), rad/s.
    pub fn mesh_rad_per_s(&self, stage: usize) -> f64 {
        self.mesh_rad_per_s[stage]
    }

    /// Mesh period of a stage (0: T1, 1: T2), s.
    pub fn mesh_period_s(&self, stage: usize) -> f64 {
        2.0 * PI / self.mesh_rad_per_s[stage]
    }

    /// Period of the whole forcing, s: the least common multiple of both
    /// mesh periods (4 T1 on the seed bench) and, with a fault, of the
    /// faulty gear's rotation period (60 T1). Exact integer arithmetic on
    /// tooth counts.
    pub fn forcing_period_s(&self) -> f64 {
        // Unit u = T1 / Z3: T1 = Z3 u, T2 = Z2 u, gear rotation periods are
        // Z_gear times its stage's mesh period.
        let z = self.params.teeth.map(u64::from);
        let mut period = lcm(z[2], z[1]);
        if let Some(f) = &self.active_fault {
            let index = self
                .params
                .gear_numbers
                .iter()
                .position(|&n| Some(n) == self.fault.map(|f| f.gear))
                .expect("active fault gear is a model gear");
            let mesh_units = if f.stage == 0 { z[2] } else { z[1] };
            period = lcm(period, z[index] * mesh_units);
        }
        period as f64 * self.mesh_period_s(0) / z[2] as f64
    }

    /// Period of the healthy forcing, s: the least common multiple of both
    /// mesh periods (4 T1 on the seed bench), with or without a fault.
    pub fn healthy_forcing_period_s(&self) -> f64 {
        let z = self.params.teeth.map(u64::from);
        lcm(z[2], z[1]) as f64 * self.mesh_period_s(0) / z[2] as f64
    }

    /// The static equilibrium state (MODEL.md section 2): x1 = b1 + F12/k12,
    /// x2 = b2 + F34/k34 with F12 = Tin/r1, F34 = (r2/r3) F12, at rest.
    pub fn static_equilibrium(&self) -> [f64; 4] {
        let [r1, r2, r3, _] = self.params.pitch_radius_m;
        let [s1, s2] = &self.params.stages;
        let f12 = self.params.input_torque_n_m / r1;
        let f34 = r2 / r3 * f12;
        let x = |f: f64, s: &super::params::StageParams| {
            let b = s.half_backlash_m;
            let d = f / s.mean_stiffness_n_per_m;
            // A negative load presses the back flanks.
            if d >= 0.0 {
                b + d
            } else {
                -b + d
            }
        };
        [x(f12, s1), 0.0, x(f34, s2), 0.0]
    }

    /// Time-varying mesh stiffness [k12(t), k34'(t)] including the fault
    /// pulse, N/m.
    pub fn mesh_stiffness_n_per_m(&self, t: f64) -> [f64; 2] {
        self.stiffness_and_error(t).0
    }

    /// Second time derivatives of the mesh errors [e12'', e34''], m/s^2.
    pub fn mesh_error_accel_m_per_s2(&self, t: f64) -> [f64; 2] {
        self.stiffness_and_error(t).1
    }

    /// Stiffness (N/m) and mesh-error acceleration (m/s^2) of both stages
    /// from one sin_cos(wm t) per stage: sin(wm t + phi) = sin(wm t) cos(phi)
    /// + cos(wm t) sin(phi).
    #[inline]
    fn stiffness_and_error(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        let mut k = [0.0; 2];
        let mut e = [0.0; 2];
        for s in 0..2 {
            let (sn, cs) = (self.mesh_rad_per_s[s] * t).sin_cos();
            k[s] = self.stage_stiffness_n_per_m(s, sn, cs);
            let [es, ec] = self.error_phase_sc[s];
            e[s] = -self.error_accel_m_per_s2[s] * (sn * ec + cs * es);
        }
        self.apply_fault_pulse(t, &mut k);
        (k, e)
    }

    /// Healthy stiffness of stage `s`, N/m, from `(sin, cos)(wm t)`.
    #[inline]
    fn stage_stiffness_n_per_m(&self, s: usize, sn: f64, cs: f64) -> f64 {
        let p = &self.params.stages[s];
        let [ks, kc] = self.stiffness_phase_sc[s];
        // sin(phase) with phase = wm t + phik; also cos(phase - pi/2).
        let first = sn * kc + cs * ks;
        let w = if self.rect_weights[s].is_empty() {
            first
        } else {
            cosine_series_from_cos(&self.rect_weights[s], first)
        };
        p.mean_stiffness_n_per_m * (1.0 + p.stiffness_variation * w)
    }

    #[inline]
    fn apply_fault_pulse(&self, t: f64, k: &mut [f64; 2]) {
        if let Some(f) = &self.active_fault {
            if f.pulse.is_on(t) {
                k[f.stage] -= f.stiffness_drop_n_per_m;
            }
        }
    }

    /// `(sin, cos)` of each stage's mesh angle `wm t` (rad), the only
    /// transcendental part of the stiffness.
    #[inline]
    pub fn mesh_angle_sin_cos(&self, t: f64) -> [(f64, f64); 2] {
        [0, 1].map(|s| (self.mesh_rad_per_s[s] * t).sin_cos())
    }

    /// Dynamic mesh forces at `t`, N, as [`GearModel::mesh_forces_n`]
    /// computes them, with the mesh angles' `(sin, cos)` given: a caller
    /// evaluating many evenly spaced times advances them by rotation
    /// through `mesh_angle_sin_cos(dt)` instead of one `sin_cos` per
    /// stage and time (round-off grows by ~1e-16 per step).
    #[inline]
    pub fn mesh_forces_from_angles_n(
        &self,
        t: f64,
        angles: &[(f64, f64); 2],
        y: &[f64; 4],
    ) -> [f64; 2] {
        let mut k = [0, 1].map(|s| self.stage_stiffness_n_per_m(s, angles[s].0, angles[s].1));
        self.apply_fault_pulse(t, &mut k);
        self.forces_with_stiffness(&k, y)
    }

    /// [`GearModel::mesh_forces_from_angles_n`] with the fault pulse's
    /// state at `t` given (`pulse_on`, as [`PulseTrain::is_on`] says; a
    /// caller walking forward in time tracks it from edge to edge instead
    /// of a division and a floor per sample): the same operations.
    #[inline]
    pub fn mesh_forces_from_angles_pulse_n(
        &self,
        angles: &[(f64, f64); 2],
        pulse_on: bool,
        y: &[f64; 4],
    ) -> [f64; 2] {
        let mut k = [
            self.stage_stiffness_n_per_m(0, angles[0].0, angles[0].1),
            self.stage_stiffness_n_per_m(1, angles[1].0, angles[1].1),
        ];
        if let Some(f) = &self.active_fault {
            if pulse_on {
                k[f.stage] -= f.stiffness_drop_n_per_m;
            }
        }
        self.forces_with_stiffness(&k, y)
    }

    /// [`GearModel::mesh_forces_from_angles_pulse_n`] for a block of
    /// samples into `f12[j]`, `f34[j]` (N), from `angles[j]`,
    /// `pulse_on[j]` and `ys[j]` (all slices at least `f12.len()` long):
    /// the same operations per sample, with the coefficients loaded once
    /// and, for the first-harmonic stiffness, the pulse and the dead zone
    /// as selects instead of branches (the per-sample call was ~48
    /// instructions a sample of a recording).
    #[inline]
    pub fn mesh_forces_block_n(
        &self,
        angles: &[[(f64, f64); 2]],
        pulse_on: &[bool],
        ys: &[[f64; 4]],
        f12: &mut [f64],
        f34: &mut [f64],
    ) {
        let n = f12.len().min(f34.len());
        let (angles, pulse_on, ys) = (&angles[..n], &pulse_on[..n], &ys[..n]);
        if !(self.rect_weights[0].is_empty() && self.rect_weights[1].is_empty()) {
            for j in 0..n {
                [f12[j], f34[j]] =
                    self.mesh_forces_from_angles_pulse_n(&angles[j], pulse_on[j], &ys[j]);
            }
            return;
        }
        let [s1, s2] = &self.params.stages;
        let (mean, variation) = (
            [s1.mean_stiffness_n_per_m, s2.mean_stiffness_n_per_m],
            [s1.stiffness_variation, s2.stiffness_variation],
        );
        let (backlash, damping) = (
            [s1.half_backlash_m, s2.half_backlash_m],
            [s1.damping_n_s_per_m, s2.damping_n_s_per_m],
        );
        let [[ks0, kc0], [ks1, kc1]] = self.stiffness_phase_sc;
        // k - 0 is k exactly, so the healthy stage's "drop" of 0 while the
        // pulse is on leaves its stiffness's bits alone.
        let drop = match &self.active_fault {
            Some(f) => std::array::from_fn(|s| {
                if s == f.stage {
                    f.stiffness_drop_n_per_m
                } else {
                    0.0
                }
            }),
            None => [0.0; 2],
        };
        let select_dead_zone = |x: f64, b: f64| {
            let (above, below) = (x - b, x + b);
            if x > b {
                above
            } else if x < -b {
                below
            } else {
                0.0
            }
        };
        for j in 0..n {
            let [(sn0, cs0), (sn1, cs1)] = angles[j];
            let y = &ys[j];
            let k0 = mean[0] * (1.0 + variation[0] * (sn0 * kc0 + cs0 * ks0));
            let k1 = mean[1] * (1.0 + variation[1] * (sn1 * kc1 + cs1 * ks1));
            let (k0, k1) = if pulse_on[j] {
                (k0 - drop[0], k1 - drop[1])
            } else {
                (k0, k1)
            };
            f12[j] = k0 * select_dead_zone(y[0], backlash[0]) + damping[0] * y[1];
            f34[j] = k1 * select_dead_zone(y[2], backlash[1]) + damping[1] * y[3];
        }
    }

    /// Dynamic mesh forces [F12, F34] = k(t) f(x, b) + c dx/dt, N.
    #[inline]
    pub fn mesh_forces_n(&self, t: f64, y: &[f64; 4]) -> [f64; 2] {
        self.forces_with_stiffness(&self.mesh_stiffness_n_per_m(t), y)
    }

    #[inline]
    fn forces_with_stiffness(&self, k: &[f64; 2], y: &[f64; 4]) -> [f64; 2] {
        let [s1, s2] = &self.params.stages;
        [
            k[0] * dead_zone(y[0], s1.half_backlash_m) + s1.damping_n_s_per_m * y[1],
            k[1] * dead_zone(y[2], s2.half_backlash_m) + s2.damping_n_s_per_m * y[3],
        ]
    }

    /// Contact states of both meshes.
    pub fn contact_states(&self, y: &[f64; 4]) -> [ContactState; 2] {
        let [s1, s2] = &self.params.stages;
        [
            ContactState::of(y[0], s1.half_backlash_m),
            ContactState::of(y[2], s2.half_backlash_m),
        ]
    }

    /// Jacobian d f / d y of the right-hand side at (t, y) (piecewise
    /// constant in y), for variational equations and Lyapunov exponents.
    pub fn jacobian(&self, t: f64, y: &[f64; 4]) -> [[f64; 4]; 4] {
        let k = self.mesh_stiffness_n_per_m(t);
        let [s1, s2] = &self.params.stages;
        let [i1, i2, i3] = self.inv_mass;
        let dk1 = k[0] * dead_zone_slope(y[0], s1.half_backlash_m);
        let dk2 = k[1] * dead_zone_slope(y[2], s2.half_backlash_m);
        let (c1, c2) = (s1.damping_n_s_per_m, s2.damping_n_s_per_m);
        [
            [0.0, 1.0, 0.0, 0.0],
            [-dk1 * i1, -c1 * i1, dk2 * i2, c2 * i2],
            [0.0, 0.0, 0.0, 1.0],
            [dk1 * i2, c1 * i2, -dk2 * i3, -c2 * i3],
        ]
    }

    /// The right-hand side's coefficients for a lane of the sweep's
    /// lockstep ensemble (`super::ensemble`), which evaluates the same
    /// expression as [`OdeSystem::rhs`] in the same order; `None` for the
    /// rectangular-wave stiffness (the ensemble handles the first harmonic
    /// only, the sweep's model).
    pub(crate) fn lane_coefficients(&self) -> Option<LaneCoefficients> {
        if !self.rect_weights.iter().all(Vec::is_empty) {
            return None;
        }
        let [s1, s2] = &self.params.stages;
        let mut fault_drop = [0.0; 2];
        if let Some(f) = &self.active_fault {
            fault_drop[f.stage] = f.stiffness_drop_n_per_m;
        }
        Some(LaneCoefficients {
            mesh_rad_per_s: self.mesh_rad_per_s,
            mean_stiffness: [s1.mean_stiffness_n_per_m, s2.mean_stiffness_n_per_m],
            stiffness_variation: [s1.stiffness_variation, s2.stiffness_variation],
            stiffness_phase_sc: self.stiffness_phase_sc,
            error_phase_sc: self.error_phase_sc,
            error_accel: self.error_accel_m_per_s2,
            half_backlash: [s1.half_backlash_m, s2.half_backlash_m],
            damping: [s1.damping_n_s_per_m, s2.damping_n_s_per_m],
            inv_mass: self.inv_mass,
            load: self.load_m_per_s2,
            fault_drop,
            pulse: self.active_fault.map(|f| f.pulse),
        })
    }

    /// Tolerances for this model: `rtol` relative, and `atol_b1` absolute
    /// in units of b1 for displacements and b1 w_h for velocities
    /// (dimensionless).
    pub fn tolerances(&self, rtol: f64, atol_b1: f64) -> Tolerances<4> {
        let x = atol_b1 * self.params.half_backlash_scale_m();
        let v = x * self.time_scale_rad_per_s();
        Tolerances {
            rtol,
            atol: [x, v, x, v],
        }
    }

    /// The same model in the paper's dimensionless form.
    pub fn dimensionless(&self) -> DimensionlessGearModel {
        DimensionlessGearModel::new(self)
    }
}

impl OdeSystem<4> for GearModel {
    #[inline]
    fn rhs(&self, t: f64, y: &[f64; 4], dydt: &mut [f64; 4]) {
        let (k, [e1, e2]) = self.stiffness_and_error(t);
        let [f12, f34] = self.forces_with_stiffness(&k, y);
        let [i1, i2, i3] = self.inv_mass;
        dydt[0] = y[1];
        dydt[1] = self.load_m_per_s2[0] - f12 * i1 + f34 * i2 - e1;
        dydt[2] = y[3];
        dydt[3] = self.load_m_per_s2[1] + f12 * i2 - f34 * i3 - e2;
    }

    fn next_discontinuity(&self, t: f64) -> Option<f64> {
        self.active_fault.map(|f| f.pulse.next_edge(t))
    }
}

/// The model in the paper's dimensionless form (eq. 6): time tau = w_h t,
/// lengths over b1, state `[x1/b1, dx1/dtau / b1, x2/b1, dx2/dtau / b1]`.
/// Written from its own dimensionless groups so that comparing it with
/// [`GearModel`] checks the scaling.
#[derive(Debug, Clone)]
pub struct DimensionlessGearModel {
    /// Omega1, Omega2 = wm / w_h.
    pub omega: [f64; 2],
    /// eps1, eps2.
    pub eps: [f64; 2],
    /// phik1, phik2, rad.
    pub phase_k: [f64; 2],
    /// phie1, phie2, rad.
    pub phase_e: [f64; 2],
    /// Half clearances over b1: beta1 = 1, beta2 = b2 / b1.
    pub beta: [f64; 2],
    /// Stiffness groups k_j / (m w_h^2): rows are the equations (x1, x2),
    /// columns the meshes (12, 34): [[k12/me1, k34/me2], [k12/me2, k34/me3]].
    pub kappa: [[f64; 2]; 2],
    /// Damping groups c_j / (m w_h), same layout as `kappa`.
    pub gamma: [[f64; 2]; 2],
    /// Load groups r1 Tin / (J1 b1 w_h^2) and r4 Tout / (J4 b1 w_h^2).
    pub load: [f64; 2],
    /// Mesh-error groups er / b1.
    pub error: [f64; 2],
    /// Fault: stage, alpha (relative to the mean stiffness), pulse in tau.
    pub fault: Option<(usize, f64, PulseTrain)>,
    rect_weights: [Vec<f64>; 2],
}

impl DimensionlessGearModel {
    fn new(m: &GearModel) -> Self {
        let p = &m.params;
        let wh = p.time_scale_rad_per_s();
        let b1 = p.half_backlash_scale_m();
        let [me1, me2, me3] = p.equivalent_masses_kg();
        let [s1, s2] = &p.stages;
        let (k12, k34) = (s1.mean_stiffness_n_per_m, s2.mean_stiffness_n_per_m);
        let (c12, c34) = (s1.damping_n_s_per_m, s2.damping_n_s_per_m);
        let w2 = wh * wh;
        Self {
            omega: [m.mesh_rad_per_s[0] / wh, m.mesh_rad_per_s[1] / wh],
            eps: [s1.stiffness_variation, s2.stiffness_variation],
            phase_k: [s1.stiffness_phase_rad, s2.stiffness_phase_rad],
            phase_e: [s1.mesh_error_phase_rad, s2.mesh_error_phase_rad],
            beta: [1.0, s2.half_backlash_m / b1],
            kappa: [
                [k12 / (me1 * w2), k34 / (me2 * w2)],
                [k12 / (me2 * w2), k34 / (me3 * w2)],
            ],
            gamma: [
                [c12 / (me1 * wh), c34 / (me2 * wh)],
                [c12 / (me2 * wh), c34 / (me3 * wh)],
            ],
            load: [
                m.load_m_per_s2[0] / (b1 * w2),
                m.load_m_per_s2[1] / (b1 * w2),
            ],
            error: [
                s1.mesh_error_amplitude_m / b1,
                s2.mesh_error_amplitude_m / b1,
            ],
            fault: m.active_fault.map(|f| {
                let k = p.stages[f.stage].mean_stiffness_n_per_m;
                (
                    f.stage,
                    f.stiffness_drop_n_per_m / k,
                    PulseTrain {
                        period: f.pulse.period * wh,
                        width: f.pulse.width * wh,
                        start: f.pulse.start * wh,
                    },
                )
            }),
            rect_weights: m.rect_weights.clone(),
        }
    }

    /// Dimensionless state from an SI state.
    pub fn scale_state(&self, model: &GearModel, y: &[f64; 4]) -> [f64; 4] {
        let b1 = model.params.half_backlash_scale_m();
        let v = b1 * model.time_scale_rad_per_s();
        [y[0] / b1, y[1] / v, y[2] / b1, y[3] / v]
    }
}

impl OdeSystem<4> for DimensionlessGearModel {
    fn rhs(&self, tau: f64, q: &[f64; 4], dq: &mut [f64; 4]) {
        let mut rel_k = [0, 1].map(|s| {
            let phase = self.omega[s] * tau + self.phase_k[s];
            let w = if self.rect_weights[s].is_empty() {
                phase.sin()
            } else {
                cosine_series(&self.rect_weights[s], phase - FRAC_PI_2)
            };
            1.0 + self.eps[s] * w
        });
        if let Some((stage, alpha, pulse)) = &self.fault {
            if pulse.is_on(tau) {
                rel_k[*stage] -= alpha;
            }
        }
        let g1 = rel_k[0] * dead_zone(q[0], self.beta[0]);
        let g2 = rel_k[1] * dead_zone(q[2], self.beta[1]);
        let e = [0, 1].map(|s| {
            -self.error[s] * self.omega[s].powi(2) * (self.omega[s] * tau + self.phase_e[s]).sin()
        });
        let (k, c) = (&self.kappa, &self.gamma);
        dq[0] = q[1];
        dq[1] = self.load[0] - k[0][0] * g1 - c[0][0] * q[1] + k[0][1] * g2 + c[0][1] * q[3] - e[0];
        dq[2] = q[3];
        dq[3] = self.load[1] + k[1][0] * g1 + c[1][0] * q[1] - k[1][1] * g2 - c[1][1] * q[3] - e[1];
    }

    fn next_discontinuity(&self, tau: f64) -> Option<f64> {
        self.fault.map(|(_, _, p)| p.next_edge(tau))
    }
}

/// sum_n w[n-1] cos(n theta), by the Chebyshev recurrence (one cos call).
#[inline]
fn cosine_series(weights: &[f64], theta: f64) -> f64 {
    cosine_series_from_cos(weights, theta.cos())
}

/// sum_n w[n-1] cos(n theta) given c1 = cos(theta) (Chebyshev recurrence
/// cos((n+1) theta) = 2 cos(theta) cos(n theta) - cos((n-1) theta)).
#[inline]
fn cosine_series_from_cos(weights: &[f64], c1: f64) -> f64 {
    let (mut prev, mut cur) = (1.0, c1);
    let mut sum = 0.0;
    for &w in weights {
        sum += w * cur;
        let next = 2.0 * c1 * cur - prev;
        prev = cur;
        cur = next;
    }
    sum
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

fn lcm(a: u64, b: u64) -> u64 {
    a / gcd(a, b) * b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gearbox::Gearbox;

    fn model(fault: Option<ToothFault>) -> GearModel {
        let p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
        GearModel::new(p, Speed::Omega1(0.31), fault).unwrap()
    }

    #[test]
    fn pulse_edges_are_consistent() {
        let p = PulseTrain {
            period: 0.3,
            width: 0.1,
            start: 0.0,
        };
        let mut t = 0.0;
        for _ in 0..2000 {
            let e = p.next_edge(t);
            assert!(e > t);
            // Just before an edge and on it the pulse state differs.
            assert_ne!(p.is_on(e), p.is_on(e.next_down()), "edge {e}");
            t = e;
        }
        // 1000 cycles, two edges each.
        assert!((t - 300.0).abs() < 1e-9);
    }

    #[test]
    fn forcing_periods_match_model_md() {
        let h = model(None);
        let t1 = h.mesh_period_s(0);
        assert!((h.mesh_period_s(1) / t1 - 4.0 / 3.0).abs() < 1e-12);
        assert!((h.forcing_period_s() / t1 - 4.0).abs() < 1e-12);
        let f = model(Some(ToothFault::new(3, 0.4)));
        assert!((f.forcing_period_s() / t1 - 60.0).abs() < 1e-12);
        let p = f.fault_pulse().unwrap();
        assert!((p.period / f.mesh_period_s(1) - 45.0).abs() < 1e-12);
        let g4 = model(Some(ToothFault::new(4, 0.4))).fault_pulse().unwrap();
        assert!((g4.period / f.mesh_period_s(1) - 60.0).abs() < 1e-12);
        let g1 = model(Some(ToothFault::new(1, 0.4)));
        assert_eq!(g1.fault_stage(), Some(0));
        assert!((g1.fault_pulse().unwrap().period / t1 - 25.0).abs() < 1e-12);
        // Input shaft turn = 25 T1; lcm(4 T1, 25 T1) = 100 T1.
        assert!((g1.forcing_period_s() / t1 - 100.0).abs() < 1e-12);
        assert!(model(Some(ToothFault::new(3, 0.0))).fault_pulse().is_none());
    }

    #[test]
    fn static_equilibrium_is_at_rest_on_average() {
        // With eps = 0 and no mesh error the equilibrium is exact.
        let mut p = ModelParams::from_gearbox(&Gearbox::seed_bench()).unwrap();
        for s in &mut p.stages {
            s.stiffness_variation = 0.0;
            s.mesh_error_amplitude_m = 0.0;
        }
        let m = GearModel::new(p, Speed::InputRpm(35.0), None).unwrap();
        let y = m.static_equilibrium();
        let mut dy = [0.0; 4];
        m.rhs(0.3, &y, &mut dy);
        // Accelerations relative to the load term r1 Tin / J1.
        let scale = m.load_m_per_s2[0];
        for v in dy {
            assert!(v.abs() < 1e-12 * scale, "{dy:?}");
        }
    }

    #[test]
    fn rectangular_wave_with_one_harmonic_is_first_harmonic() {
        let h = model(None);
        let r = model(None)
            .with_stiffness_shape(StiffnessShape::RectangularWave { harmonics: 1 })
            .unwrap();
        for i in 0..100 {
            let t = i as f64 * 1.3e-4;
            let (a, b) = (h.mesh_stiffness_n_per_m(t), r.mesh_stiffness_n_per_m(t));
            for s in 0..2 {
                assert!((a[s] - b[s]).abs() < 1e-9 * a[s]);
            }
        }
    }

    #[test]
    fn rectangular_wave_converges_to_two_levels() {
        // Many harmonics: the stiffness sits near mean (1 + eps (1-d)/A1)
        // during double contact and mean (1 - eps d / A1) during single
        // contact, A1 = (2/pi) sin(pi d).
        let r = model(None)
            .with_stiffness_shape(StiffnessShape::RectangularWave { harmonics: 64 })
            .unwrap();
        let p = r.params().stages[0];
        let d = p.contact_ratio - 1.0;
        let a1 = 2.0 / PI * (PI * d).sin();
        let high = p.mean_stiffness_n_per_m * (1.0 + p.stiffness_variation * (1.0 - d) / a1);
        let low = p.mean_stiffness_n_per_m * (1.0 - p.stiffness_variation * d / a1);
        // Centre of the double-contact interval: phase wm t + phik = pi/2
        // (where the first harmonic sin(phase) peaks).
        let t_mesh = r.mesh_period_s(0);
        let t_double = (FRAC_PI_2 - p.stiffness_phase_rad) / (2.0 * PI) * t_mesh;
        let t_single = t_double + 0.5 * t_mesh;
        // Truncation error of a 64-term series away from the jumps: ~1 %.
        let tol = 0.02 * p.mean_stiffness_n_per_m;
        assert!((r.mesh_stiffness_n_per_m(t_double)[0] - high).abs() < tol);
        assert!((r.mesh_stiffness_n_per_m(t_single)[0] - low).abs() < tol);
    }

    #[test]
    fn fault_deeper_than_the_smallest_stiffness_is_rejected() {
        // Rectangular wave on stage 2 (d = 0.76, eps = 0.37): single-contact
        // stiffness ~ 1 - 0.37 * 0.76 / ((2/pi) sin(0.76 pi)) = 0.355 of the
        // mean, so alpha = 0.4 would make it negative during the pulse.
        let r = model(Some(ToothFault::new(3, 0.4)))
            .with_stiffness_shape(StiffnessShape::RectangularWave { harmonics: 32 });
        assert!(matches!(
            r,
            Err(ModelError::Parameter {
                name: "fault_degree",
                ..
            })
        ));
        let ok = model(Some(ToothFault::new(3, 0.2)))
            .with_stiffness_shape(StiffnessShape::RectangularWave { harmonics: 32 })
            .unwrap();
        let min = ok.min_relative_stiffness[1];
        assert!(min > 0.2 && min < 0.355, "{min}"); // Gibbs overshoot lowers it
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = model(Some(ToothFault::new(3, 0.4)));
        let mut y = m.static_equilibrium();
        y[1] = 0.01;
        y[3] = -0.02;
        let t = 1e-3;
        let jac = m.jacobian(t, &y);
        let (mut f0, mut f1) = ([0.0; 4], [0.0; 4]);
        m.rhs(t, &y, &mut f0);
        for j in 0..4 {
            let h = 1e-6 * y[j].abs().max(1e-6);
            let mut yp = y;
            yp[j] += h;
            m.rhs(t, &yp, &mut f1);
            for i in 0..4 {
                let fd = (f1[i] - f0[i]) / h;
                assert!(
                    (fd - jac[i][j]).abs() <= 1e-6 * jac[i][j].abs().max(1.0),
                    "{i}{j}"
                );
            }
        }
    }

    /// The block evaluation of the mesh forces equals the per-sample one
    /// bit for bit: healthy, faulty on either stage with the pulse on and
    /// off, the rectangular-wave stiffness, states in contact on either
    /// side and inside the clearance.
    #[test]
    fn mesh_forces_block_equals_per_sample_bit_for_bit() {
        let rect = model(None)
            .with_stiffness_shape(StiffnessShape::RectangularWave { harmonics: 8 })
            .unwrap();
        let models = [
            model(None),
            model(Some(ToothFault::new(1, 0.4))),
            model(Some(ToothFault::new(4, 0.3))),
            rect,
        ];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for m in &models {
            let b = [0, 1].map(|s| m.params().stages[s].half_backlash_m);
            let n = 300;
            let angles: Vec<[(f64, f64); 2]> = (0..n)
                .map(|j| m.mesh_angle_sin_cos(j as f64 * 1.3e-3))
                .collect();
            let on: Vec<bool> = (0..n).map(|j| j % 3 == 0).collect();
            let ys: Vec<[f64; 4]> = (0..n)
                .map(|_| [6.0 * b[0] * next(), next(), 6.0 * b[1] * next(), next()])
                .collect();
            let (mut f12, mut f34) = (vec![0.0; n], vec![0.0; n]);
            m.mesh_forces_block_n(&angles, &on, &ys, &mut f12, &mut f34);
            for j in 0..n {
                let [u, v] = m.mesh_forces_from_angles_pulse_n(&angles[j], on[j], &ys[j]);
                assert_eq!(u.to_bits(), f12[j].to_bits(), "F12 at {j}");
                assert_eq!(v.to_bits(), f34[j].to_bits(), "F34 at {j}");
            }
        }
    }
}
