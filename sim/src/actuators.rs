//! Actuator dynamics: rotor speed lags and tilt servos, with injectable faults.
//!
//! - Rotor `j` follows its command with a first-order lag whose time constant differs up and
//!   down (`time_constant_up_s`, `time_constant_down_s`), discretized exactly:
//!   `w += (w_cmd - w) (1 - exp(-dt / tau))`. Commands are clamped to
//!   `[speed_min_rad_s, speed_max_rad_s]`; a commanded 0 stops the rotor.
//! - Servo `i` follows its tilt command with a first-order lag (`servo_time_constant_s`) whose
//!   step is clamped to `tilt_rate_max_rad_s * dt`, and its angle to the arm's tilt range.
//! - The wrench the plant feels is the model's forward function of the *actual* speeds and
//!   tilts ([`omav_model::Vehicle::body_wrench`]), not of the commands. It is evaluated from
//!   parameter tables made once, with the model's operations in the model's order: bit for
//!   bit the model's result (a test compares the two).
//!
//! Faults: a failed rotor (or every rotor of a failed group) spins down to zero whatever it is
//! commanded; a stuck servo holds its angle.

use nalgebra::Vector3;
use omav_model::math::sin_cos;
use omav_model::{Vehicle, Wrench};

/// A fault to inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum ActuatorFault {
    /// One rotor produces nothing.
    RotorFailed {
        /// Arm index.
        arm: usize,
        /// Rotor index within the arm.
        rotor: usize,
    },
    /// Every rotor of a group produces nothing.
    GroupFailed {
        /// Arm index.
        arm: usize,
    },
    /// The tilt servo of a group holds its current angle.
    ServoStuck {
        /// Arm index.
        arm: usize,
    },
}

/// One rotor's parameters, copied out of the vehicle so the per-step loops read one flat
/// array.
#[derive(Debug, Clone, Copy)]
struct RotorTable {
    arm: usize,
    speed_min_rad_s: f64,
    speed_max_rad_s: f64,
    thrust_coefficient: f64,
    /// `drag_sign * drag_coefficient`, N m s^2.
    signed_drag: f64,
    time_constant_up_s: f64,
    time_constant_down_s: f64,
    /// Lag gains `1 - exp(-dt / tau)` for [`Actuators::gain_dt`]: up, down.
    gain_up: f64,
    gain_down: f64,
}

/// One group's geometry and servo parameters.
#[derive(Debug, Clone, Copy)]
struct ArmTable {
    position: Vector3<f64>,
    vertical: Vector3<f64>,
    lateral: Vector3<f64>,
    tilt_min_rad: f64,
    tilt_max_rad: f64,
    tilt_rate_max_rad_s: f64,
    servo_time_constant_s: f64,
    /// Servo lag gain for [`Actuators::gain_dt`].
    gain: f64,
    /// The group's rotors: `rotors[first..end]`.
    first: usize,
    end: usize,
}

/// Actual state of every actuator.
///
/// The parameters of the vehicle it is built for are copied into flat tables at
/// construction; the `vehicle` arguments of the methods must be that vehicle.
#[derive(Debug, Clone)]
pub struct Actuators {
    /// Actual rotor speeds, rad/s, arm by arm.
    pub rotor_speeds_rad_s: Vec<f64>,
    /// Actual tilt angles, rad.
    pub tilt_angles_rad: Vec<f64>,
    /// Tilt rates of the last step, rad/s.
    pub tilt_rates_rad_s: Vec<f64>,
    rotor_failed: Vec<bool>,
    servo_stuck: Vec<bool>,
    rotor_arm: Vec<(usize, usize)>,
    rotors: Vec<RotorTable>,
    arms: Vec<ArmTable>,
    /// The step the lag gains are computed for, s (NaN: none yet).
    gain_dt: f64,
}

fn lag_gain(dt: f64, tau: f64) -> f64 {
    if tau > 0.0 {
        -(-dt / tau).exp_m1()
    } else {
        1.0
    }
}

impl Actuators {
    /// Every rotor stopped and every tilt at zero (clamped into its range).
    #[must_use]
    pub fn new(vehicle: &Vehicle) -> Self {
        let rotor_arm = vehicle
            .arms
            .iter()
            .enumerate()
            .flat_map(|(i, a)| (0..a.rotors.len()).map(move |j| (i, j)))
            .collect::<Vec<_>>();
        let rotors = rotor_arm
            .iter()
            .map(|&(i, j)| {
                let r = &vehicle.arms[i].rotors[j];
                RotorTable {
                    arm: i,
                    speed_min_rad_s: r.speed_min_rad_s,
                    speed_max_rad_s: r.speed_max_rad_s,
                    thrust_coefficient: r.thrust_coefficient,
                    signed_drag: r.drag_sign * r.drag_coefficient,
                    time_constant_up_s: r.time_constant_up_s,
                    time_constant_down_s: r.time_constant_down_s,
                    gain_up: f64::NAN,
                    gain_down: f64::NAN,
                }
            })
            .collect();
        let mut end = 0;
        let arms = vehicle
            .arms
            .iter()
            .map(|a| {
                end += a.rotors.len();
                (a, end - a.rotors.len(), end)
            })
            .map(|(a, first, end)| ArmTable {
                position: a.position(),
                vertical: a.vertical_axis(),
                lateral: a.lateral_axis(),
                tilt_min_rad: a.tilt_min_rad,
                tilt_max_rad: a.tilt_max_rad,
                tilt_rate_max_rad_s: a.tilt_rate_max_rad_s,
                servo_time_constant_s: a.servo_time_constant_s,
                gain: f64::NAN,
                first,
                end,
            })
            .collect();
        Self {
            rotor_speeds_rad_s: vec![0.0; rotor_arm.len()],
            tilt_angles_rad: vehicle
                .arms
                .iter()
                .map(|a| 0.0_f64.clamp(a.tilt_min_rad, a.tilt_max_rad))
                .collect(),
            tilt_rates_rad_s: vec![0.0; vehicle.group_count()],
            rotor_failed: vec![false; rotor_arm.len()],
            servo_stuck: vec![false; vehicle.group_count()],
            rotor_arm,
            rotors,
            arms,
            gain_dt: f64::NAN,
        }
    }

    /// Sets speeds and tilts directly (for a start at hover).
    pub fn set_state(&mut self, speeds: &[f64], tilts: &[f64]) {
        self.rotor_speeds_rad_s.copy_from_slice(speeds);
        self.tilt_angles_rad.copy_from_slice(tilts);
    }

    /// Injects a fault. Indices out of range are ignored and reported as `false`.
    pub fn inject(&mut self, vehicle: &Vehicle, fault: ActuatorFault) -> bool {
        match fault {
            ActuatorFault::RotorFailed { arm, rotor } => {
                let Some(k) = self.rotor_arm.iter().position(|&p| p == (arm, rotor)) else {
                    return false;
                };
                self.rotor_failed[k] = true;
            }
            ActuatorFault::GroupFailed { arm } => {
                if arm >= vehicle.group_count() {
                    return false;
                }
                for (k, &(i, _)) in self.rotor_arm.iter().enumerate() {
                    if i == arm {
                        self.rotor_failed[k] = true;
                    }
                }
            }
            ActuatorFault::ServoStuck { arm } => {
                let Some(s) = self.servo_stuck.get_mut(arm) else {
                    return false;
                };
                *s = true;
            }
        }
        true
    }

    /// Advances every actuator by `dt` seconds toward its command (`vehicle`: the one the
    /// actuators were built for; its parameters are read from the tables made then).
    pub fn step(&mut self, _vehicle: &Vehicle, speed_cmd: &[f64], tilt_cmd: &[f64], dt: f64) {
        if self.gain_dt != dt {
            // The physics step is fixed: compute the exponentials once, not every step.
            for r in &mut self.rotors {
                r.gain_up = lag_gain(dt, r.time_constant_up_s);
                r.gain_down = lag_gain(dt, r.time_constant_down_s);
            }
            for a in &mut self.arms {
                a.gain = lag_gain(dt, a.servo_time_constant_s);
            }
            self.gain_dt = dt;
        }
        let speed_cmd = &speed_cmd[..self.rotors.len()];
        for (((r, w), &failed), &cmd) in self
            .rotors
            .iter()
            .zip(self.rotor_speeds_rad_s.iter_mut())
            .zip(&self.rotor_failed)
            .zip(speed_cmd)
        {
            // `0 < cmd <= MAX`: positive and finite (NaN fails both comparisons).
            let target = if failed || !(cmd > 0.0 && cmd <= f64::MAX) {
                0.0
            } else {
                cmd.clamp(r.speed_min_rad_s, r.speed_max_rad_s)
            };
            let gain = if target > *w { r.gain_up } else { r.gain_down };
            *w += (target - *w) * gain;
        }
        let tilt_cmd = &tilt_cmd[..self.arms.len()];
        for ((((arm, a), rate), &stuck), &cmd) in self
            .arms
            .iter()
            .zip(self.tilt_angles_rad.iter_mut())
            .zip(self.tilt_rates_rad_s.iter_mut())
            .zip(&self.servo_stuck)
            .zip(tilt_cmd)
        {
            if stuck || !cmd.is_finite() {
                *rate = 0.0;
                continue;
            }
            let target = cmd.clamp(arm.tilt_min_rad, arm.tilt_max_rad);
            let max_step = arm.tilt_rate_max_rad_s * dt;
            let delta = ((target - *a) * arm.gain).clamp(-max_step, max_step);
            let next = (*a + delta).clamp(arm.tilt_min_rad, arm.tilt_max_rad);
            *rate = (next - *a) / dt;
            *a = next;
        }
    }

    /// The wrench the actuators make now, body frame about the body origin: the model's
    /// forward function [`omav_model::Vehicle::body_wrench`] of the actual speeds and tilts
    /// (zero for a non-finite state, as the model's error), evaluated from the tables with
    /// the same operations in the same order, so the result is bit for bit the model's.
    #[must_use]
    pub fn wrench(&self, _vehicle: &Vehicle) -> Wrench {
        let finite = |x: &[f64]| x.iter().all(|v| v.is_finite());
        if !finite(&self.rotor_speeds_rad_s) || !finite(&self.tilt_angles_rad) {
            return Wrench::default();
        }
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        for (arm, &a) in self.arms.iter().zip(&self.tilt_angles_rad) {
            let (s, c) = sin_cos(a);
            let d = arm.vertical * c + arm.lateral * s;
            let p = arm.position;
            for k in arm.first..arm.end {
                let w = self.rotor_speeds_rad_s[k];
                let r = &self.rotors[k];
                let w2 = w * w;
                let f = d * (r.thrust_coefficient * w2);
                force += f;
                torque += p.cross(&f) + d * (r.signed_drag * w2);
            }
        }
        Wrench { force, torque }
    }

    /// Thrust of each group now, N.
    #[must_use]
    pub fn group_thrusts_n(&self, vehicle: &Vehicle) -> Vec<f64> {
        let mut out = vec![0.0; vehicle.group_count()];
        self.group_thrusts_into(vehicle, &mut out);
        out
    }

    /// Thrust of each group now, N, written into `out` (one entry per group).
    pub fn group_thrusts_into(&self, _vehicle: &Vehicle, out: &mut [f64]) {
        out.fill(0.0);
        for (r, &w) in self.rotors.iter().zip(&self.rotor_speeds_rad_s) {
            out[r.arm] += r.thrust_coefficient * w * w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table-driven wrench is the model's forward function bit for bit (random speeds
    /// and tilts, on the paper's vehicle and on one with unequal rotors).
    #[test]
    fn wrench_is_the_models_forward_function() {
        let mut rng = crate::rng::Rng::new(11);
        let mut odd = Vehicle::bodie2019();
        for (i, arm) in odd.arms.iter_mut().enumerate() {
            arm.tilt_axis = [0.0, 1.0, 0.0];
            arm.thrust_axis_at_zero_tilt = [0.0, 0.0, 1.0];
            arm.position_m[2] = 0.01 * i as f64;
            for (j, r) in arm.rotors.iter_mut().enumerate() {
                r.thrust_coefficient *= 1.0 + 0.1 * (i + j) as f64;
                r.drag_coefficient *= 1.0 + 0.2 * j as f64;
            }
        }
        for v in [Vehicle::bodie2019(), odd] {
            let mut a = Actuators::new(&v);
            for _ in 0..200 {
                let speeds: Vec<f64> = (0..v.rotor_count())
                    .map(|_| rng.uniform_in(0.0, 1000.0))
                    .collect();
                let tilts: Vec<f64> = (0..v.group_count())
                    .map(|_| rng.uniform_in(-3.2, 3.2))
                    .collect();
                a.set_state(&speeds, &tilts);
                let expected = v.body_wrench(&speeds, &tilts).unwrap();
                assert_eq!(a.wrench(&v), expected);
                let mut thrusts = vec![0.0; v.group_count()];
                a.group_thrusts_into(&v, &mut thrusts);
                for (i, arm) in v.arms.iter().enumerate() {
                    let k0: usize = v.arms[..i].iter().map(|a| a.rotors.len()).sum();
                    let f: f64 = arm
                        .rotors
                        .iter()
                        .enumerate()
                        .map(|(j, r)| r.thrust_coefficient * speeds[k0 + j] * speeds[k0 + j])
                        .sum();
                    assert!((thrusts[i] - f).abs() <= 1e-12 * f.max(1.0));
                }
            }
            a.set_state(
                &vec![f64::NAN; v.rotor_count()],
                &vec![0.0; v.group_count()],
            );
            assert_eq!(a.wrench(&v), Wrench::default());
        }
    }

    #[test]
    fn rotor_step_response_matches_the_lags() {
        let v = Vehicle::bodie2019();
        let mut a = Actuators::new(&v);
        let dt = 1e-3;
        let up = v.arms[0].rotors[0].time_constant_up_s;
        let down = v.arms[0].rotors[0].time_constant_down_s;
        let cmd = vec![800.0; 12];
        let tilt = vec![0.0; 6];
        let mut t = 0.0;
        for _ in 0..100 {
            a.step(&v, &cmd, &tilt, dt);
            t += dt;
            let expected = 800.0 * (1.0 - (-t / up).exp());
            assert!((a.rotor_speeds_rad_s[0] - expected).abs() < 1e-9);
        }
        // Down to idle with the other time constant.
        let w0 = a.rotor_speeds_rad_s[0];
        let idle = vec![100.0; 12];
        let mut t = 0.0;
        for _ in 0..100 {
            a.step(&v, &idle, &tilt, dt);
            t += dt;
            let expected = 100.0 + (w0 - 100.0) * (-t / down).exp();
            assert!((a.rotor_speeds_rad_s[0] - expected).abs() < 1e-9);
        }
        // Commands above the limit are clamped.
        for _ in 0..2000 {
            a.step(&v, &[5000.0; 12], &tilt, dt);
        }
        assert!(a.rotor_speeds_rad_s.iter().all(|&w| w <= 1000.0 + 1e-9));
    }

    #[test]
    fn tilt_rate_never_exceeds_the_limit() {
        let v = Vehicle::bodie2019();
        let mut a = Actuators::new(&v);
        let dt = 1e-3;
        let rate = v.arms[0].tilt_rate_max_rad_s;
        let mut max_rate: f64 = 0.0;
        for k in 0..3000 {
            let target = if (k / 500) % 2 == 0 { 2.0 } else { -2.0 };
            let before = a.tilt_angles_rad.clone();
            a.step(&v, &[500.0; 12], &[target; 6], dt);
            for (now, was) in a.tilt_angles_rad.iter().zip(&before) {
                max_rate = max_rate.max((now - was).abs() / dt);
            }
        }
        assert!(max_rate <= rate * (1.0 + 1e-12), "max rate {max_rate}");
        // The limit is reached (the test exercises it).
        assert!(max_rate > 0.99 * rate);
    }

    #[test]
    fn faults_stop_rotors_and_freeze_servos() {
        let v = Vehicle::bodie2019();
        let mut a = Actuators::new(&v);
        a.set_state(&[600.0; 12], &[0.3; 6]);
        assert!(a.inject(&v, ActuatorFault::GroupFailed { arm: 2 }));
        assert!(a.inject(&v, ActuatorFault::ServoStuck { arm: 1 }));
        assert!(!a.inject(&v, ActuatorFault::GroupFailed { arm: 9 }));
        for _ in 0..2000 {
            a.step(&v, &[600.0; 12], &[-0.5; 6], 1e-3);
        }
        assert!(a.rotor_speeds_rad_s[4] < 1e-6 && a.rotor_speeds_rad_s[5] < 1e-6);
        assert!((a.rotor_speeds_rad_s[0] - 600.0).abs() < 1e-6);
        assert_eq!(a.tilt_angles_rad[1], 0.3);
        assert!((a.tilt_angles_rad[0] + 0.5).abs() < 1e-6);
    }
}
