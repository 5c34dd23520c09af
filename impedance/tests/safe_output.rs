//! The controller never emits NaN: each non-finite input gives its documented status and safe
//! output (held wrench, gravity compensation with damping, or the law without the estimate),
//! huge inputs that overflow are caught, and the vee attitude error loses stiffness past
//! 90 deg where the log map keeps it.

use omav_impedance::{
    AttitudeErrorKind, BodyState, ControlStatus, ImpedanceConfig, ImpedanceController, Setpoint,
};
use omav_model::nalgebra::{Matrix3, Vector3};
use omav_model::so3::exp_so3;
use omav_model::{Vehicle, Wrench};

fn controller(config: &ImpedanceConfig) -> (Vehicle, ImpedanceController) {
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let ctrl = ImpedanceController::new(&vehicle, config).unwrap();
    (vehicle, ctrl)
}

#[test]
fn non_finite_inputs_give_documented_safe_outputs() {
    let (vehicle, mut ctrl) = controller(&ImpedanceConfig::default());
    let r = exp_so3(&Vector3::new(0.1, -0.2, 0.3));
    let mut state = BodyState::at_rest(Vector3::new(0.1, 0.0, 1.0), r);
    state.velocity_body_m_s = Vector3::new(0.2, -0.1, 0.05);
    state.angular_velocity_body_rad_s = Vector3::new(0.1, 0.0, -0.1);
    let sp = Setpoint::hold(Vector3::new(0.0, 0.0, 1.0), Matrix3::identity());
    let est = Wrench::new(Vector3::new(1.0, 2.0, -1.0), Vector3::new(0.1, 0.0, 0.2));

    // Before any good step, a bad state holds the level hover wrench.
    let mut bad = state;
    bad.position_m.x = f64::NAN;
    let out = ctrl.update(&bad, &sp, &est);
    assert_eq!(out.status, ControlStatus::NonFiniteState);
    assert_eq!(
        out.wrench,
        Wrench::new(Vector3::new(0.0, 0.0, vehicle.weight_n()), Vector3::zeros())
    );

    let good = ctrl.update(&state, &sp, &est);
    assert!(good.status.is_nominal());
    for field in 0..4 {
        let mut bad = state;
        match field {
            0 => bad.attitude[(1, 2)] = f64::INFINITY,
            1 => bad.velocity_body_m_s.y = f64::NAN,
            2 => bad.angular_velocity_body_rad_s.z = f64::NEG_INFINITY,
            _ => bad.position_m.z = f64::NAN,
        }
        let out = ctrl.update(&bad, &sp, &est);
        assert_eq!(out.status, ControlStatus::NonFiniteState);
        assert_eq!(out.wrench, good.wrench, "holds the previous wrench");
    }

    // Bad set point: gravity compensation with velocity damping.
    let mut bad_sp = sp;
    bad_sp.angular_acceleration_rad_s2.x = f64::NAN;
    let out = ctrl.update(&state, &bad_sp, &est);
    assert_eq!(out.status, ControlStatus::NonFiniteSetpoint);
    let d = ctrl.damping_body();
    let want_f = r.transpose() * Vector3::new(0.0, 0.0, vehicle.weight_n())
        - d.fixed_view::<3, 3>(0, 0) * state.velocity_body_m_s;
    let want_t = -(d.fixed_view::<3, 3>(3, 3) * state.angular_velocity_body_rad_s);
    assert!((out.wrench.force - want_f).norm() < 1e-12);
    assert!((out.wrench.torque - want_t).norm() < 1e-12);

    // Bad estimate: the law without it.
    let bad_est = Wrench::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
    let out = ctrl.update(&state, &sp, &bad_est);
    assert_eq!(out.status, ControlStatus::NonFiniteEstimate);
    let zero = ctrl.update(&state, &sp, &Wrench::default());
    assert_eq!(out.wrench, zero.wrench);

    // Finite but huge: overflow is caught and the previous wrench held.
    let mut huge = state;
    huge.position_m = Vector3::new(1e308, -1e308, 1e308);
    let out = ctrl.update(&huge, &sp, &est);
    assert!(out.wrench.is_finite());
    assert_eq!(out.status, ControlStatus::NonFiniteOutput);
    assert_eq!(out.wrench, zero.wrench);
}

#[test]
fn vee_error_loses_stiffness_past_90_degrees() {
    let log_cfg = ImpedanceConfig {
        attitude_error: AttitudeErrorKind::Log,
        ..ImpedanceConfig::default()
    };
    let vee_cfg = ImpedanceConfig {
        attitude_error: AttitudeErrorKind::Vee,
        ..ImpedanceConfig::default()
    };
    let (_, mut log_ctrl) = controller(&log_cfg);
    let (_, mut vee_ctrl) = controller(&vee_cfg);
    let sp = Setpoint::hold(Vector3::zeros(), Matrix3::identity());
    let torque = |ctrl: &mut ImpedanceController, angle: f64| {
        let s = BodyState::at_rest(Vector3::zeros(), exp_so3(&Vector3::new(0.0, 0.0, angle)));
        ctrl.update(&s, &sp, &Wrench::default()).wrench.torque.z
    };
    // Restoring torque (negative) grows with the angle for the log map...
    let l = [60.0f64, 120.0, 170.0].map(|d| torque(&mut log_ctrl, d.to_radians()));
    assert!(l[0] > l[1] && l[1] > l[2] && l[2] < 0.0);
    // ...and shrinks past 90 deg for the vee error.
    let v = [60.0f64, 90.0, 120.0, 170.0].map(|d| torque(&mut vee_ctrl, d.to_radians()));
    assert!(v[1] < v[0] && v[2] > v[1] && v[3] > v[2] && v[3] < 0.0);
    // Identical to first order.
    let small = 1e-4;
    assert!((torque(&mut log_ctrl, small) - torque(&mut vee_ctrl, small)).abs() < 1e-10);
}

#[test]
fn rejects_bad_configs_naming_the_field() {
    let vehicle = Vehicle::bodie2019();
    type Mutation = fn(&mut ImpedanceConfig);
    let cases: [(Mutation, &str); 5] = [
        (|c| c.mass_multipliers[2] = -0.25, "mass_multipliers[2]"),
        (
            |c| c.inertia_multipliers[0] = f64::NAN,
            "inertia_multipliers[0]",
        ),
        (
            |c| c.gains.natural_frequency_rad_s[5] = 0.0,
            "gains.natural_frequency_rad_s[5]",
        ),
        (
            |c| c.gains.stiffness = Some([1.0, 1.0, 1.0, 1.0, 0.0, 1.0]),
            "gains.stiffness[4]",
        ),
        (|c| c.phi_t_rad = f64::INFINITY, "phi_t_rad"),
    ];
    for (mutate, field) in cases {
        let mut c = ImpedanceConfig::default();
        mutate(&mut c);
        let err = ImpedanceController::new(&vehicle, &c).unwrap_err();
        assert!(err.to_string().contains(field), "{field}: {err}");
    }
}
