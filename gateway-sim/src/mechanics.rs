//! The positioning error model: what makes a simulated fibre land somewhere other than
//! where its counted steps say, and what makes the camera see it somewhere else again.
//!
//! Every part is off in [`ErrorModel::default`] (the mechanics are then exact, as they
//! always were: steps → angles with only the fault-settable constant `gear_error`, and
//! no random draw is made, so existing scenarios and recordings replay bit for bit).
//! [`ErrorModel::moons`] switches every part on, sized to the MOONS test rig
//! (paper facts §5.2: **35.8 µm mean blind accuracy, 12.0 µm repeatability**). The parts,
//! each switched on by giving it non-zero sizes:
//!
//! 1. **Gearbox** ([`Gearbox`]): per FPU and arm, the output angle error (deg) is a smooth
//!    function of the arm's position
//!    `e(s) = c·θ + Σₖ aₖ sin(k·θ + φₖ) + b sin(θₘ + ψ) − e(0)`, with θ the output angle
//!    from the datum (rad), θₘ = 2π·s/20 the motor angle (20 steps a motor turn:
//!    `ALPHA_STEPS_PER_DEGREE = 20 × 2050.18 / 360`), `c` a small constant scale error.
//!    `aₖ sin(kθ + φₖ)` is drawn as `xₖ sin kθ + yₖ cos kθ` with `xₖ, yₖ ~ N(0, σₖ²)` (so the
//!    term's rms over θ and FPUs is σₖ), likewise `b`, and `c ~ N(0, σ_c²)`. The curve is
//!    zero at the datum, whose switch sits on the output and so defines the position
//!    there. Draws come from a ChaCha8 stream keyed by the grid seed with the FPU index as
//!    its stream number: an FPU's curve depends on nothing else. The constant relative
//!    `gear_error` of [`crate::node::Physical`] (a fault may set it) still applies on top.
//! 2. **Repeatability** ([`Repeatability`]): when a motion ends (the firmware has no step
//!    pulse due any more, or lost power), each arm that moved gets a new random output
//!    error `e' = √(1 − f)·e + σ_full·√f·ξ`, `ξ ~ N(0, 1)`, `f = max(travel / full, floor)`
//!    capped at 1, where travel is the steps it moved since its last draw and `full` the
//!    steps of a full move (360° alpha, 180° beta). A full move lands with a fresh error
//!    of σ_full; a short one keeps most of the error it started with and adds a little
//!    (the error stays σ_full in the long run whatever the moves): a correction move of a
//!    few steps therefore corrects the error the camera saw, as on a real gear train,
//!    instead of the arm jumping to a new random place. Draws come from the grid's own stream
//!    (seed-derived), apart from the gateway jitter and the camera: switching it on changes
//!    no other draw. **Backlash** ([`ErrorModel::backlash_deg`]): the output lags the
//!    motor by half the backlash, `−sign(last motion)·b/2` (0 before the arm first moves).
//!    Both offsets live in `Physical` and enter `Physical::angles()`, so contact and the
//!    camera see the same truth.
//! 3. **Camera** ([`Camera`]): each exposure ([`crate::Grid::exposure`]; the TCP camera
//!    uses it too when the model's camera is on) adds independent
//!    Gaussian centroid noise of σ per axis (DESI's fibre view camera reaches ~3 µm) and,
//!    optionally, a smooth displacement field over the plate re-drawn every exposure
//!    (dome turbulence): per axis `A·√(2/M)·Σⱼ cos(kⱼ·p + φⱼ)` with `M` modes,
//!    `kⱼ ~ N(0, I/L²)`, `φⱼ ~ U(0, 2π)`, whose covariance between points `r` apart is
//!    `A² exp(−r²/2L²)` (random Fourier features of a Gaussian kernel).
//! 4. **Thermal expansion** ([`Thermal`]): the true FPU centres are the layout's scaled
//!    about the plate centre (the layout origin) by `1 + α·ΔT`, ΔT the plate temperature
//!    above the reference at which the layout holds ([`crate::Grid::set_plate_temperature`]).
//!    The MOONS preset takes α = 12 × 10⁻⁶/K (steel plate). The world's contact model and
//!    the camera take the same centres.
//!
//! How the MOONS preset is sized: a fibre error from arm errors δα, δβ (rad) is
//! `|d|² ≈ r²δα² + l₂²δβ²` with r the fibre's radius from the FPU centre (mean r² = 353 mm²
//! over beta, l₁ = 8, l₂ = 17 mm), so 0.1° on each arm is ≈45 µm. The gearbox harmonics
//! (rms 0.067°, 0.036°, 0.018° for periods of 1, ½ and ⅓ output turn, 0.0002° per motor
//! turn, scale 2.7 × 10⁻⁵) with a 0.02° backlash and the repeatability give blind moves
//! from the datum to random targets a mean fibre error of ≈36 µm (measured by
//! `tests/errors.rs`: 35.7 µm, 35.5 µm of it the gearbox's). The repeatability
//! σ_full = 0.0271° per arm gives `√(353 + 289)·σ` = 12 µm rms for a full move (measured
//! 12.4 µm at beta 90°), with a floor of 5 % of the travel (σ ≥ 0.22 σ_full).
//!
//! The curve's slope stays small: the motor-turn term, the steepest (period 20 steps),
//! is kept at 0.0002° so that even a 4σ draw speeds an arm by under 3 % (the harmonics
//! add under 1 %), within the margin of the world's speed bound
//! ([`crate::world::MAX_STEP_RATE`]), so contacts are still found in time. Jumps the bound does not cover (a move error drawn, backlash
//! taken up, the plate's temperature set) make the world look at the FPU's pairs again.
//!
//! Without the gearbox calibration the rig makes, a controller correcting blind moves
//! with the camera sees this error shrink towards the repeatability and camera noise.

use focal_plane::Point;
use focal_plane::kinematics::{ALPHA_STEPS_PER_DEGREE, BETA_STEPS_PER_DEGREE};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Steps of one motor turn.
pub const STEPS_PER_MOTOR_TURN: f64 = 20.0;

/// A full move of each arm (deg): what the repeatability's `full_move_deg` refers to.
pub const FULL_MOVE_DEG: [f64; 2] = [360.0, 180.0];

/// Steps per degree of each arm.
pub const STEPS_PER_DEGREE: [f64; 2] = [ALPHA_STEPS_PER_DEGREE, BETA_STEPS_PER_DEGREE];

/// Salt of the gearbox curves' key (the FPU index is the stream).
const GEARBOX_SALT: u64 = 0x6765_6172_626f_7865;
/// Salt of the per-move stream.
pub(crate) const MOVES_SALT: u64 = 0x7265_7065_6174_6162;
/// Salt of the camera's exposure stream.
pub(crate) const EXPOSURE_SALT: u64 = 0x6578_706f_7375_7265;

/// The whole error model (a scenario's `[errors]` section).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ErrorModel {
    /// Gearbox transmission error.
    pub gearbox: Gearbox,
    /// Random error per move.
    pub repeatability: Repeatability,
    /// Total backlash of each arm (alpha, beta), output degrees.
    pub backlash_deg: [f64; 2],
    /// The metrology camera's errors.
    pub camera: Camera,
    /// Thermal expansion of the focal plate.
    pub thermal: Thermal,
}

/// Gearbox transmission error: rms sizes of its terms (output degrees).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gearbox {
    /// Rms of the gear-turn harmonics k = 1, 2, … (deg): `harmonics_deg[k-1]`.
    pub harmonics_deg: Vec<f64>,
    /// Rms of the motor-turn term (deg at the output).
    pub motor_turn_deg: f64,
    /// Rms of the constant relative scale error (dimensionless).
    pub scale: f64,
}

/// Repeatability: the random error per move.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Repeatability {
    /// σ of each arm's output error (alpha, beta) after a full move (deg).
    pub full_move_deg: [f64; 2],
    /// Smallest travel fraction the σ is computed for (short moves still scatter).
    pub floor: f64,
}

/// The metrology camera.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Camera {
    /// Centroid noise σ per axis per exposure (mm).
    pub centroid_sigma_mm: f64,
    /// Turbulence displacement rms per axis (mm); 0 = none.
    pub turbulence_mm: f64,
    /// Turbulence correlation length L (mm).
    pub turbulence_length_mm: f64,
    /// Fourier modes per axis drawn per exposure.
    pub turbulence_modes: usize,
}

/// Thermal expansion of the focal plate.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Thermal {
    /// Linear expansion coefficient of the plate (1/K); 0 = none.
    pub expansion_per_k: f64,
    /// Plate temperature above the layout's reference at start (K).
    pub delta_k: f64,
}

impl ErrorModel {
    /// No error at all (the default).
    pub fn none() -> ErrorModel {
        ErrorModel::default()
    }

    /// Every part on, sized to the MOONS test rig (§5.2) and DESI's camera.
    pub fn moons() -> ErrorModel {
        ErrorModel {
            gearbox: Gearbox {
                harmonics_deg: vec![0.067, 0.036, 0.018],
                motor_turn_deg: 0.0002,
                scale: 2.7e-5,
            },
            repeatability: Repeatability {
                full_move_deg: [0.0271, 0.0271],
                floor: 0.05,
            },
            backlash_deg: [0.02, 0.02],
            camera: Camera {
                centroid_sigma_mm: 0.003,
                turbulence_mm: 0.0025,
                turbulence_length_mm: 75.0,
                turbulence_modes: 16,
            },
            thermal: Thermal {
                expansion_per_k: 12e-6,
                delta_k: 0.0,
            },
        }
    }

    /// Whether any part acting on the FPUs' mechanics is on.
    pub fn mechanics_on(&self) -> bool {
        self.gearbox.harmonics_deg.iter().any(|&a| a != 0.0)
            || self.gearbox.motor_turn_deg != 0.0
            || self.gearbox.scale != 0.0
            || self.repeatability.full_move_deg.iter().any(|&s| s != 0.0)
            || self.backlash_deg.iter().any(|&b| b != 0.0)
    }

    /// The mechanics of FPU `index` on a grid of seed `seed` (`None` with the mechanics
    /// off): deterministic, whatever else is drawn.
    pub fn fpu(&self, seed: u64, index: usize) -> Option<FpuMechanics> {
        if !self.mechanics_on() {
            return None;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ GEARBOX_SALT);
        rng.set_stream(index as u64);
        let g = &self.gearbox;
        let mut curve = || {
            let mut c = GearCurve {
                scale: g.scale * gauss(&mut rng),
                harmonics: g
                    .harmonics_deg
                    .iter()
                    .map(|&s| [s * gauss(&mut rng), s * gauss(&mut rng)])
                    .collect(),
                motor: [
                    g.motor_turn_deg * gauss(&mut rng),
                    g.motor_turn_deg * gauss(&mut rng),
                ],
                at_datum: 0.0,
            };
            c.at_datum = c.raw(0.0, 0.0);
            c
        };
        let gear = [curve(), curve()];
        Some(FpuMechanics {
            gear,
            backlash_deg: self.backlash_deg,
            full_move_deg: self.repeatability.full_move_deg,
            floor: self.repeatability.floor,
        })
    }

    /// The true position of a point of the plate (an FPU centre) at plate temperature
    /// `delta_k` above the reference: the one place thermal expansion is applied.
    pub fn thermal_position(&self, nominal: Point, delta_k: f64) -> Point {
        let k = self.thermal.expansion_per_k * delta_k;
        if k == 0.0 {
            nominal
        } else {
            Point::new(nominal.x * (1.0 + k), nominal.y * (1.0 + k))
        }
    }
}

impl Camera {
    /// Whether the camera adds any error (then the simulated camera server exposes with
    /// it instead of its own `sigma_mm`).
    pub fn is_on(&self) -> bool {
        self.centroid_sigma_mm != 0.0 || self.turbulence_mm != 0.0
    }
}

/// One arm's gearbox curve.
#[derive(Debug, Clone, PartialEq)]
pub struct GearCurve {
    /// Constant relative scale error.
    pub scale: f64,
    /// Gear-turn harmonic k+1: sine and cosine coefficients (deg).
    pub harmonics: Vec<[f64; 2]>,
    /// Motor-turn term: sine and cosine coefficients (deg).
    pub motor: [f64; 2],
    /// The raw curve at the datum, subtracted.
    at_datum: f64,
}

impl GearCurve {
    fn raw(&self, theta: f64, motor: f64) -> f64 {
        let mut e = self.scale * theta.to_degrees();
        for (k, [x, y]) in self.harmonics.iter().enumerate() {
            let (s, c) = ((k + 1) as f64 * theta).sin_cos();
            e += x * s + y * c;
        }
        let (s, c) = motor.sin_cos();
        e + self.motor[0] * s + self.motor[1] * c
    }

    /// Output angle error (deg) at `steps` from the datum of an arm of
    /// `steps_per_degree`.
    pub fn error_deg(&self, steps: i64, steps_per_degree: f64) -> f64 {
        let theta = (steps as f64 / steps_per_degree).to_radians();
        let motor = std::f64::consts::TAU * steps as f64 / STEPS_PER_MOTOR_TURN;
        self.raw(theta, motor) - self.at_datum
    }
}

/// The drawn mechanics of one FPU.
#[derive(Debug, Clone, PartialEq)]
pub struct FpuMechanics {
    /// Gearbox curves (alpha, beta).
    pub gear: [GearCurve; 2],
    /// Total backlash (deg).
    pub backlash_deg: [f64; 2],
    /// Repeatability σ of a full move (deg).
    pub full_move_deg: [f64; 2],
    /// Smallest travel fraction.
    pub floor: f64,
}

impl FpuMechanics {
    /// Output error of arm `i` (deg) at `steps`, gearbox only.
    pub fn gearbox_deg(&self, i: usize, steps: i64) -> f64 {
        self.gear[i].error_deg(steps, STEPS_PER_DEGREE[i])
    }

    /// The backlash offset of arm `i` (deg) after a last motion of sign `direction`.
    pub fn backlash_offset_deg(&self, i: usize, direction: i8) -> f64 {
        -(direction as f64) * self.backlash_deg[i] / 2.0
    }

    /// Arm `i`'s error after a move of `travel` steps that started with error `before`
    /// (deg), for a standard normal draw `xi`.
    pub fn move_error_deg(&self, i: usize, travel: u64, before: f64, xi: f64) -> f64 {
        let fraction = self.fraction(i, travel);
        (1.0 - fraction).sqrt() * before + self.full_move_deg[i] * fraction.sqrt() * xi
    }

    /// Whether a move of arm `i` draws anything (its repeatability is on).
    pub fn scatters(&self, i: usize) -> bool {
        self.full_move_deg[i] > 0.0
    }

    fn fraction(&self, i: usize, travel: u64) -> f64 {
        let full = FULL_MOVE_DEG[i] * STEPS_PER_DEGREE[i];
        (travel as f64 / full).min(1.0).max(self.floor)
    }
}

/// One exposure's turbulence: a smooth displacement field over the plate.
#[derive(Debug, Clone, PartialEq)]
pub struct Turbulence {
    /// Per axis: modes (kx, ky, phase) in 1/mm and rad.
    modes: [Vec<[f64; 3]>; 2],
    /// Amplitude factor A·√(2/M) (mm).
    scale: f64,
}

impl Turbulence {
    /// Draws a field for one exposure.
    pub fn draw<R: Rng>(camera: &Camera, rng: &mut R) -> Turbulence {
        let m = camera.turbulence_modes.max(1);
        let l = camera.turbulence_length_mm.max(f64::MIN_POSITIVE);
        let mut axis = || {
            (0..m)
                .map(|_| {
                    [
                        gauss(rng) / l,
                        gauss(rng) / l,
                        std::f64::consts::TAU * rng.random::<f64>(),
                    ]
                })
                .collect()
        };
        let modes = [axis(), axis()];
        Turbulence {
            modes,
            scale: camera.turbulence_mm * (2.0 / m as f64).sqrt(),
        }
    }

    /// The displacement (mm) at `p`.
    pub fn at(&self, p: Point) -> Point {
        let d = |modes: &[[f64; 3]]| {
            self.scale
                * modes
                    .iter()
                    .map(|[kx, ky, ph]| (kx * p.x + ky * p.y + ph).cos())
                    .sum::<f64>()
        };
        Point::new(d(&self.modes[0]), d(&self.modes[1]))
    }
}

/// A standard normal draw (Box–Muller from two uniforms).
pub fn gauss<R: Rng>(rng: &mut R) -> f64 {
    let u1 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
