//! The simulated world: plant, actuators, environment and disturbances stepped together at the
//! physics rate, with sub-steps while in contact, recording every contact.

use nalgebra::Vector3;
use omav_model::Vehicle;
use serde::{Deserialize, Serialize};

use crate::actuators::{ActuatorFault, Actuators};
use crate::disturbance::{DisturbanceState, Disturbances};
use crate::environment::{ContactSample, Environment};
use crate::plant::{AppliedWrench, BodyState, Plant};

/// Physics settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Physics rate, Hz (at least 1 kHz is recommended).
    pub rate_hz: f64,
    /// Most sub-steps in one physics step while in contact.
    pub max_substeps: usize,
    /// Relative error of the true mass against the vehicle file (0.02: 2 % heavier).
    pub mass_error: f64,
    /// Centre of mass relative to the vehicle's body origin, body frame, m.
    pub com_offset_body_m: [f64; 3],
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            max_substeps: 64,
            mass_error: 0.0,
            com_offset_body_m: [0.0; 3],
        }
    }
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    /// The vehicle (its actuator model).
    pub vehicle: Vehicle,
    /// True mass properties.
    pub plant: Plant,
    /// True state.
    pub state: BodyState,
    /// Actuator states.
    pub actuators: Actuators,
    /// Surfaces.
    pub environment: Environment,
    /// Disturbances.
    pub disturbances: DisturbanceState,
    /// Simulated time, s.
    pub time_s: f64,
    /// Physics step, s.
    pub dt_s: f64,
    max_substeps: usize,
    /// Contacts at the end of the last step.
    pub contacts: Vec<ContactSample>,
    scratch: Vec<ContactSample>,
    /// Sub-steps taken in the last step.
    pub last_substeps: usize,
    /// Largest number of sub-steps taken in one step so far.
    pub max_substeps_taken: usize,
    tip_body_from_com: Vector3<f64>,
    tip_mass_kg: f64,
    /// The state `contacts` was computed for.
    contacts_state: Option<BodyState>,
}

impl World {
    /// A world with the body at `state` and the actuators stopped.
    #[must_use]
    pub fn new(
        vehicle: Vehicle,
        physics: &PhysicsConfig,
        environment: Environment,
        disturbances: Disturbances,
        state: BodyState,
        seed: u64,
    ) -> Self {
        let plant = Plant::new(
            &vehicle,
            physics.mass_error,
            Vector3::from(physics.com_offset_body_m),
        );
        let tip_body_from_com = vehicle.tool_tip_body_m() - plant.com_offset_body_m;
        // Effective mass at the tip for motion across the tool: 1 / (1/m + l^2 / J_min).
        let j_min = plant.inertia_kg_m2.symmetric_eigenvalues().min().max(1e-9);
        let tip_mass_kg = 1.0 / (1.0 / plant.mass_kg + tip_body_from_com.norm_squared() / j_min);
        Self {
            actuators: Actuators::new(&vehicle),
            vehicle,
            plant,
            state,
            environment,
            disturbances: DisturbanceState::new(disturbances, seed ^ 0xD15),
            time_s: 0.0,
            dt_s: 1.0 / physics.rate_hz,
            max_substeps: physics.max_substeps.max(1),
            contacts: Vec::new(),
            scratch: Vec::new(),
            last_substeps: 0,
            max_substeps_taken: 0,
            tip_body_from_com,
            tip_mass_kg,
            contacts_state: None,
        }
    }

    /// Injects an actuator fault; `false` when its indices name no actuator.
    pub fn inject(&mut self, fault: ActuatorFault) -> bool {
        self.actuators.inject(&self.vehicle, fault)
    }

    /// World position of the tool tip's centre, m.
    #[must_use]
    pub fn tip_position_m(&self) -> Vector3<f64> {
        self.state.point_world(&self.tip_body_from_com)
    }

    /// Position of the vehicle's body origin (what sensors report), world frame, m.
    #[must_use]
    pub fn origin_position_m(&self) -> Vector3<f64> {
        self.state.point_world(&(-self.plant.com_offset_body_m))
    }

    /// Velocity of the body origin, world frame, m/s.
    #[must_use]
    pub fn origin_velocity_m_s(&self) -> Vector3<f64> {
        self.state
            .point_velocity_world(&(-self.plant.com_offset_body_m))
    }

    /// Advances one physics step with the actuator commands held.
    pub fn step(&mut self, speed_cmd: &[f64], tilt_cmd: &[f64]) {
        let dt = self.dt_s;
        self.actuators.step(&self.vehicle, speed_cmd, tilt_cmd, dt);
        self.disturbances.step(dt);
        let act = self.actuators.wrench(&self.vehicle);
        let c = self.plant.com_offset_body_m;
        let act_torque_com = act.torque - c.cross(&act.force);
        let wind = self.disturbances.wind_force_n();
        let radius = self.vehicle.tool.tip_radius_m;
        let tip_b = self.tip_body_from_com;

        // Sub-steps from the contact state at the start of the step: the contacts recorded at
        // the end of the previous step, unless the state was changed from outside since.
        if self.contacts_state != Some(self.state) {
            let tip = self.state.point_world(&tip_b);
            let tip_v = self.state.point_velocity_world(&tip_b);
            self.environment
                .tip_contacts(self.time_s, &tip, &tip_v, radius, &mut self.contacts);
        }
        let stable = self
            .environment
            .stable_step_s(&self.contacts, self.tip_mass_kg);
        let n = if stable.is_finite() {
            ((dt / stable).ceil() as usize).clamp(1, self.max_substeps)
        } else {
            1
        };
        let h = dt / n as f64;
        // The first RK4 stage of the first sub-step is evaluated at the state and time the
        // contacts above belong to: their force is reused instead of queried again.
        let mut start_contact = Some(
            self.contacts
                .iter()
                .map(ContactSample::force_on_tool_n)
                .sum(),
        );
        let no_surfaces = self.environment.surfaces.is_empty();
        for k in 0..n {
            let t = self.time_s + k as f64 * h;
            let rope = self.disturbances.rope_force_n(t + 0.5 * h);
            let env = &self.environment;
            let scratch = &mut self.scratch;
            self.state = self.plant.step(&self.state, h, |s| {
                let r = s.rotation();
                let contact: Vector3<f64> = if let Some(f) = start_contact.take() {
                    f
                } else if no_surfaces {
                    Vector3::zeros()
                } else {
                    let tip = s.point_world(&tip_b);
                    let tip_v = s.point_velocity_world(&tip_b);
                    env.tip_contacts(t, &tip, &tip_v, radius, scratch);
                    scratch.iter().map(ContactSample::force_on_tool_n).sum()
                };
                let at_tip = contact + rope;
                AppliedWrench {
                    force_world_n: r * act.force + wind + at_tip,
                    torque_body_nm: act_torque_com + tip_b.cross(&(r.transpose() * at_tip)),
                }
            });
        }
        self.time_s += dt;
        self.last_substeps = n;
        self.max_substeps_taken = self.max_substeps_taken.max(n);
        let tip = self.state.point_world(&tip_b);
        let tip_v = self.state.point_velocity_world(&tip_b);
        self.environment
            .tip_contacts(self.time_s, &tip, &tip_v, radius, &mut self.contacts);
        self.contacts_state = Some(self.state);
    }

    /// Total contact force on the tool now, world frame, N.
    #[must_use]
    pub fn contact_force_n(&self) -> Vector3<f64> {
        self.contacts
            .iter()
            .map(ContactSample::force_on_tool_n)
            .sum()
    }

    /// Total external wrench on the body now (contact, rope, wind) about the body origin in the
    /// body frame, for comparing with an estimator: `[force; torque]`.
    #[must_use]
    pub fn external_wrench_body(&self) -> omav_model::Wrench {
        let r = self.state.rotation();
        let at_tip = self.contact_force_n() + self.disturbances.rope_force_n(self.time_s);
        let wind = self.disturbances.wind_force_n();
        let f_b = r.transpose() * (at_tip + wind);
        let tip_from_origin = self.vehicle.tool_tip_body_m();
        let c = self.plant.com_offset_body_m;
        let t_b =
            tip_from_origin.cross(&(r.transpose() * at_tip)) + c.cross(&(r.transpose() * wind));
        omav_model::Wrench::new(f_b, t_b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::{ContactParams, ShapeConfig, SurfaceConfig};
    use std::path::Path;

    fn hover_speeds(v: &Vehicle, mass: f64) -> Vec<f64> {
        let share = mass * v.gravity_m_s2 / v.group_count() as f64;
        v.arms
            .iter()
            .flat_map(|a| vec![a.speed_for_thrust(share); a.rotors.len()])
            .collect()
    }

    #[test]
    fn hover_solution_holds_the_body_still() {
        let v = Vehicle::bodie2019();
        let mut w = World::new(
            v.clone(),
            &PhysicsConfig::default(),
            Environment::default(),
            Disturbances::default(),
            BodyState::at_rest(Vector3::new(0.0, 0.0, 1.0)),
            1,
        );
        let speeds = hover_speeds(&v, v.mass_kg);
        w.actuators.set_state(&speeds, &[0.0; 6]);
        for _ in 0..5000 {
            w.step(&speeds, &[0.0; 6]);
        }
        assert!((w.state.position_m - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
        assert!(w.state.angular_velocity_rad_s.norm() < 1e-12);
    }

    /// A body resting its tool on a wall with a constant push: the steady normal force equals
    /// the push, the force never crosses zero, and the penetration is push / k.
    #[test]
    fn constant_push_on_a_wall_is_steady() {
        let v = Vehicle::bodie2019();
        let env = Environment::new(
            &[SurfaceConfig {
                name: "wall".into(),
                shape: ShapeConfig::Wall {
                    point_m: [0.6 + 0.01, 0.0, 0.0],
                    normal: [-1.0, 0.0, 0.0],
                },
                contact: ContactParams::default(),
                force_sensor: true,
            }],
            Path::new("."),
        )
        .unwrap();
        let mut w = World::new(
            v.clone(),
            &PhysicsConfig::default(),
            env,
            Disturbances::default(),
            BodyState::at_rest(Vector3::new(0.0, 0.0, 1.0)),
            1,
        );
        let push = 10.0;
        // Hover thrust plus a tilt that makes `push` N along +x: each group tilted so its
        // lateral components add up (groups at 30 + 60 i deg: lateral axis (sin psi, -cos psi)).
        let speeds = hover_speeds(&v, v.mass_kg);
        let mut min_force: f64 = f64::INFINITY;
        let mut last = 0.0;
        // Apply the push as a constant body force through the wind channel (the actuators'
        // own dynamics are tested elsewhere): the wall must balance it.
        w.disturbances = DisturbanceState::new(
            Disturbances {
                pulls: vec![],
                wind: crate::disturbance::Wind {
                    mean_n: [push, 0.0, 0.0],
                    gust_std_n: 0.0,
                    gust_time_constant_s: 1.0,
                },
            },
            0,
        );
        w.actuators.set_state(&speeds, &[0.0; 6]);
        for k in 0..8000 {
            w.step(&speeds, &[0.0; 6]);
            let f = w.contacts.iter().map(|c| c.normal_force_n).sum::<f64>();
            if k > 1000 {
                min_force = min_force.min(f);
            }
            last = f;
        }
        assert!((last - push).abs() < 0.01 * push, "steady force {last}");
        assert!(
            min_force > 0.0,
            "contact chattered: force reached {min_force}"
        );
        let pen = w.contacts[0].penetration_m;
        assert!(
            (pen - push / 5000.0).abs() < 0.02 * push / 5000.0,
            "penetration {pen}"
        );
    }
}
