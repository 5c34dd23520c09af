//! Exact identities of the law: with `M_v = M` (unit multipliers) the estimate drops out and
//! eq. (6) is PD plus gravity compensation (plus `w x J w` and the feed-forward when the
//! vehicle rotates or the set point moves), for any estimate; with a zero estimate the same
//! holds for any multipliers. The PD is computed here from scratch: `K~ = w^2 M`,
//! `D~ = 2 zeta w M` for the default gains (isotropic per block, so frame-independent), and the
//! errors from the state; agreement to 1e-12 relative over many random states.

mod common;

use common::Rng;
use omav_impedance::{
    AttitudeErrorKind, BodyState, ControlStatus, ImpedanceConfig, ImpedanceController, Preset,
    Setpoint,
};
use omav_model::nalgebra::{Vector3, Vector6};
use omav_model::so3::{attitude_error_log, attitude_error_vee, exp_so3};
use omav_model::{Vehicle, Wrench};

fn reference_law(
    vehicle: &Vehicle,
    attitude_error: AttitudeErrorKind,
    s: &BodyState,
    sp: &Setpoint,
) -> Wrench {
    let (m, j) = (vehicle.mass_kg, vehicle.inertia());
    let (wt, wr, zeta) = (
        omav_impedance::config::DEFAULT_TRANSLATIONAL_NATURAL_FREQUENCY_RAD_S,
        omav_impedance::config::DEFAULT_ROTATIONAL_NATURAL_FREQUENCY_RAD_S,
        omav_impedance::config::DEFAULT_DAMPING_RATIO,
    );
    let r = s.attitude;
    let e_p = r.transpose() * (s.position_m - sp.position_m);
    let e_v = s.velocity_body_m_s - r.transpose() * sp.velocity_m_s;
    let e_r = match attitude_error {
        AttitudeErrorKind::Log => attitude_error_log(&sp.attitude, &r),
        AttitudeErrorKind::Vee => attitude_error_vee(&sp.attitude, &r),
    };
    let w = s.angular_velocity_body_rad_s;
    let w_d = r.transpose() * sp.attitude * sp.angular_velocity_rad_s;
    let e_w = w - w_d;
    let alpha_d = r.transpose() * sp.attitude * sp.angular_acceleration_rad_s2 - w.cross(&w_d);
    let gravity = r.transpose() * Vector3::new(0.0, 0.0, m * vehicle.gravity_m_s2);
    let force = gravity + r.transpose() * sp.acceleration_m_s2 * m
        - e_p * (m * wt * wt)
        - e_v * (2.0 * zeta * wt * m);
    let torque =
        j * alpha_d + w.cross(&(j * w)) - j * e_r * (wr * wr) - j * e_w * (2.0 * zeta * wr);
    Wrench::new(force, torque)
}

fn random_pair(rng: &mut Rng, moving: bool) -> (BodyState, Setpoint) {
    let state = BodyState {
        position_m: rng.vec3(2.0),
        attitude: exp_so3(&rng.vec3(1.5)),
        velocity_body_m_s: rng.vec3(1.0),
        angular_velocity_body_rad_s: if moving {
            rng.vec3(1.0)
        } else {
            Vector3::zeros()
        },
    };
    let mut sp = Setpoint::hold(rng.vec3(2.0), exp_so3(&rng.vec3(1.5)));
    if moving {
        sp.velocity_m_s = rng.vec3(1.0);
        sp.acceleration_m_s2 = rng.vec3(2.0);
        sp.angular_velocity_rad_s = rng.vec3(1.0);
        sp.angular_acceleration_rad_s2 = rng.vec3(2.0);
    }
    (state, sp)
}

fn check(config: &ImpedanceConfig, estimate_scale: f64, moving: bool) {
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let mut ctrl = ImpedanceController::new(&vehicle, config).unwrap();
    let mut rng = Rng(42);
    for _ in 0..500 {
        let (s, sp) = random_pair(&mut rng, moving);
        let est = Wrench::new(rng.vec3(estimate_scale), rng.vec3(estimate_scale));
        let out = ctrl.update(&s, &sp, &est);
        assert_eq!(out.status, ControlStatus::Nominal);
        let want = reference_law(&vehicle, config.attitude_error, &s, &sp).to_vector();
        let got = out.wrench.to_vector();
        assert!(
            (got - want).norm() <= 1e-12 * want.norm().max(1.0),
            "config {config:?}\ngot  {got:?}\nwant {want:?}"
        );
    }
}

#[test]
fn unit_multipliers_give_pd_plus_gravity_for_any_estimate() {
    for phi in [30.0f64, 90.0] {
        for attitude_error in [AttitudeErrorKind::Log, AttitudeErrorKind::Vee] {
            let config = ImpedanceConfig {
                phi_t_rad: phi.to_radians(),
                mass_multipliers: [1.0; 3],
                inertia_multipliers: [1.0; 3],
                attitude_error,
                ..ImpedanceConfig::default()
            };
            // At rest with a hovering set point: exactly PD + gravity compensation.
            check(&config, 20.0, false);
            // Moving: PD + gravity + w x J w + M a_d.
            check(&config, 20.0, true);
        }
    }
}

#[test]
fn zero_estimate_gives_pd_plus_gravity_for_every_preset() {
    for p in Preset::ALL {
        check(&p.config(), 0.0, false);
        check(&p.config(), 0.0, true);
    }
}

#[test]
fn unit_multipliers_make_the_estimate_gain_exactly_zero() {
    for phi in [30.0f64, 90.0] {
        let config = ImpedanceConfig {
            phi_t_rad: phi.to_radians(),
            mass_multipliers: [1.0; 3],
            inertia_multipliers: [1.0; 3],
            ..ImpedanceConfig::default()
        };
        let mut vehicle = Vehicle::bodie2019();
        config.apply_tool_angle(&mut vehicle);
        let ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
        assert_eq!(
            ctrl.estimate_gain_body(),
            omav_model::nalgebra::Matrix6::zeros()
        );
        let m = ctrl.apparent_inertia_body();
        let mut want = Vector6::repeat(vehicle.mass_kg);
        want.fixed_rows_mut::<3>(3)
            .copy_from(&vehicle.inertia().diagonal());
        assert!((m.diagonal() - want).norm() < 1e-15);
    }
}
