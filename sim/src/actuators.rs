//! Actuator dynamics: rotor speed lags and tilt servos, with injectable faults.
//!
//! - Rotor `j` follows its command with a first-order lag whose time constant differs up and
//!   down (`time_constant_up_s`, `time_constant_down_s`), discretized exactly:
//!   `w += (w_cmd - w) (1 - exp(-dt / tau))`. Commands are clamped to
//!   `[speed_min_rad_s, speed_max_rad_s]`; a commanded 0 stops the rotor.
//! - Servo `i` follows its tilt command with a first-order lag (`servo_time_constant_s`) whose
//!   step is clamped to `tilt_rate_max_rad_s * dt`, and its angle to the arm's tilt range.
//! - The wrench the plant feels is the model's forward function of the *actual* speeds and
//!   tilts ([`omav_model::Vehicle::body_wrench`]), not of the commands.
//!
//! Faults: a failed rotor (or every rotor of a failed group) spins down to zero whatever it is
//! commanded; a stuck servo holds its angle.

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

/// Actual state of every actuator.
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
    /// Lag gains `1 - exp(-dt / tau)` for the last `dt`: (dt, rotor up, rotor down, servo).
    gains: (f64, Vec<f64>, Vec<f64>, Vec<f64>),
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
            gains: (f64::NAN, Vec::new(), Vec::new(), Vec::new()),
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

    /// Advances every actuator by `dt` seconds toward its command.
    pub fn step(&mut self, vehicle: &Vehicle, speed_cmd: &[f64], tilt_cmd: &[f64], dt: f64) {
        if self.gains.0 != dt {
            // The physics step is fixed: compute the exponentials once, not every step.
            let rotors = || {
                self.rotor_arm
                    .iter()
                    .map(|&(i, j)| &vehicle.arms[i].rotors[j])
            };
            self.gains = (
                dt,
                rotors()
                    .map(|r| lag_gain(dt, r.time_constant_up_s))
                    .collect(),
                rotors()
                    .map(|r| lag_gain(dt, r.time_constant_down_s))
                    .collect(),
                vehicle
                    .arms
                    .iter()
                    .map(|a| lag_gain(dt, a.servo_time_constant_s))
                    .collect(),
            );
        }
        for (k, &(i, j)) in self.rotor_arm.iter().enumerate() {
            let r = &vehicle.arms[i].rotors[j];
            let target = if self.rotor_failed[k] || !speed_cmd[k].is_finite() || speed_cmd[k] <= 0.0
            {
                0.0
            } else {
                speed_cmd[k].clamp(r.speed_min_rad_s, r.speed_max_rad_s)
            };
            let w = self.rotor_speeds_rad_s[k];
            let gain = if target > w {
                self.gains.1[k]
            } else {
                self.gains.2[k]
            };
            self.rotor_speeds_rad_s[k] = w + (target - w) * gain;
        }
        for (i, arm) in vehicle.arms.iter().enumerate() {
            let a = self.tilt_angles_rad[i];
            if self.servo_stuck[i] || !tilt_cmd[i].is_finite() {
                self.tilt_rates_rad_s[i] = 0.0;
                continue;
            }
            let target = tilt_cmd[i].clamp(arm.tilt_min_rad, arm.tilt_max_rad);
            let max_step = arm.tilt_rate_max_rad_s * dt;
            let delta = ((target - a) * self.gains.3[i]).clamp(-max_step, max_step);
            let next = (a + delta).clamp(arm.tilt_min_rad, arm.tilt_max_rad);
            self.tilt_rates_rad_s[i] = (next - a) / dt;
            self.tilt_angles_rad[i] = next;
        }
    }

    /// The wrench the actuators make now, body frame about the body origin.
    #[must_use]
    pub fn wrench(&self, vehicle: &Vehicle) -> Wrench {
        vehicle
            .body_wrench(&self.rotor_speeds_rad_s, &self.tilt_angles_rad)
            .unwrap_or_default()
    }

    /// Thrust of each group now, N.
    #[must_use]
    pub fn group_thrusts_n(&self, vehicle: &Vehicle) -> Vec<f64> {
        let mut out = vec![0.0; vehicle.group_count()];
        self.group_thrusts_into(vehicle, &mut out);
        out
    }

    /// Thrust of each group now, N, written into `out` (one entry per group).
    pub fn group_thrusts_into(&self, vehicle: &Vehicle, out: &mut [f64]) {
        out.fill(0.0);
        for (k, &(i, j)) in self.rotor_arm.iter().enumerate() {
            let w = self.rotor_speeds_rad_s[k];
            out[i] += vehicle.arms[i].rotors[j].thrust_coefficient * w * w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
