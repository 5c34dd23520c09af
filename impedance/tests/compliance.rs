//! Selective compliance with the real estimator in the loop (`K_I` = 1/s, 250 Hz, wrench held
//! between ticks, plant eq. (1) by RK4): under a constant push the steady deviation along an
//! axis with multiplier `lambda` is `F / (lambda k)` (`k = m w^2` or `J w^2`, the stiffness
//! of eq. (6)): `lambda < 1` yields more than the PD alone, `lambda = 5` rejects. These are the
//! trends of the paper's rope pulls (tests 1-3 along `x_b`, tests 4-5 in yaw) and of the
//! contact presets (compliant along `z_t` only).

mod common;

use common::{Plant, stack};
use omav_impedance::{ImpedanceConfig, ImpedanceController, Setpoint, WrenchEstimator};
use omav_model::nalgebra::{Matrix3, Vector3, Vector6};
use omav_model::so3::log_so3;
use omav_model::{RigidBody, Vehicle};

/// Steady pose error `[R_d^T (p - p_d); log(R_d^T R)]` after `t_end` s under a constant
/// world-frame wrench (applied at the body origin, attitude held level).
fn steady_deviation(preset: &str, push_world: Vector6<f64>) -> (Vector6<f64>, Vehicle) {
    let config = ImpedanceConfig::preset(preset).unwrap();
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let body = RigidBody::of(&vehicle);
    let mut ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
    let mut est = WrenchEstimator::from_vehicle(&vehicle, &config.estimator).unwrap();
    let p_d = Vector3::new(0.0, 0.0, 1.0);
    let setpoint = Setpoint::hold(p_d, Matrix3::identity());
    let mut plant = Plant::at_rest(body, p_d, Matrix3::identity());
    let dt = 0.004;
    let sub = 4;
    let mut tau_a = ctrl.last_wrench();
    for _ in 0..(25.0 / dt) as usize {
        let s = plant.state();
        let e = est.update(dt, &s.attitude, &s.velocity(), &tau_a);
        tau_a = ctrl.update(&s, &setpoint, &e.wrench).wrench;
        let held = tau_a.to_vector();
        for _ in 0..sub {
            plant.step(dt / sub as f64, |s| {
                // World-fixed push seen in the body frame.
                let rt = s.attitude.transpose();
                let f = rt * Vector3::new(push_world[0], push_world[1], push_world[2]);
                let t = rt * Vector3::new(push_world[3], push_world[4], push_world[5]);
                held + stack(&f, &t)
            });
        }
    }
    let x_p = plant.position_m - p_d;
    let x_r = log_so3(&plant.attitude);
    (stack(&x_p, &x_r), vehicle)
}

fn k_trans(v: &Vehicle) -> f64 {
    let w = omav_impedance::config::DEFAULT_TRANSLATIONAL_NATURAL_FREQUENCY_RAD_S;
    v.mass_kg * w * w
}

fn assert_close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 0.01 * want.abs(),
        "{what}: got {got}, want {want} (1%)"
    );
}

#[test]
fn contact_presets_yield_along_tool_axis_and_reject_across() {
    let f = 3.0;
    // phi_t = 90 deg: z_t = x_b, x_t = -z_b, y_t = y_b; level attitude, so world = body.
    let (along, v) = steady_deviation("push-and-slide", Vector6::new(-f, 0.0, 0.0, 0.0, 0.0, 0.0));
    let k = k_trans(&v);
    assert_close(along[0], -f / (0.25 * k), "push-and-slide along z_t");
    let (across, _) = steady_deviation("push-and-slide", Vector6::new(0.0, f, 0.0, 0.0, 0.0, 0.0));
    assert_close(across[1], f / (5.0 * k), "push-and-slide along y_t");
    // Along z_t the push moves the vehicle 20 times as far as across it.
    assert_close(along[0].abs() / across[1].abs(), 20.0, "compliance ratio");
    // force-eval-2 (m_z* = 2) is stiffer along z_t than the PD alone.
    let (stiff, _) = steady_deviation("force-eval-2", Vector6::new(-f, 0.0, 0.0, 0.0, 0.0, 0.0));
    assert_close(stiff[0], -f / (2.0 * k), "force-eval-2 along z_t");
}

#[test]
fn tof_servoing_yields_along_the_declined_tool_axis() {
    let f = 2.0;
    let config = ImpedanceConfig::preset("tof-servoing").unwrap();
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let z_t = vehicle.tool_axis_body();
    let push = -z_t * f;
    let (dev, v) = steady_deviation("tof-servoing", stack(&push, &Vector3::zeros()));
    let x = Vector3::new(dev[0], dev[1], dev[2]);
    let k = k_trans(&v);
    assert_close(
        x.dot(&z_t),
        -f / (0.5 * k),
        "tof-servoing along z_t at 30 deg",
    );
    assert!(
        (x - z_t * x.dot(&z_t)).norm() < 1e-3 * x.norm(),
        "deviation off z_t: {x:?}"
    );
}

#[test]
fn rope_pull_trends_along_x_b() {
    let f = 10.0;
    let pull = Vector6::new(-f, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (d1, v) = steady_deviation("rope-pull-1", pull);
    let (d2, _) = steady_deviation("rope-pull-2", pull);
    let (d3, _) = steady_deviation("rope-pull-3", pull);
    let k = k_trans(&v);
    assert_close(d1[0], -f / (0.25 * k), "rope-pull-1");
    assert_close(d2[0], -f / (0.1 * k), "rope-pull-2");
    assert_close(d3[0], -f / (5.0 * k), "rope-pull-3");
    // Test 2 moves more than test 1, test 3 rejects (the paper: under 0.3 m for 25 N).
    assert!(d2[0].abs() > d1[0].abs() && d1[0].abs() > 10.0 * d3[0].abs());
    let (d3_25, _) = steady_deviation("rope-pull-3", pull * 2.5);
    assert!(
        d3_25[0].abs() < 0.3,
        "25 N with rope-pull-3 moved {} m",
        d3_25[0]
    );
    // m_z* = 1 along z_b: the plain PD stiffness.
    let (dz, _) = steady_deviation("rope-pull-1", Vector6::new(0.0, 0.0, -f, 0.0, 0.0, 0.0));
    assert_close(dz[2], -f / k, "rope-pull-1 along z_b");
}

#[test]
fn rope_pull_yaw_compliance_and_rejection() {
    let t = 1.0;
    let twist = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, t);
    let (d4, v) = steady_deviation("rope-pull-4", twist);
    let (d5, _) = steady_deviation("rope-pull-5", twist);
    let w = omav_impedance::config::DEFAULT_ROTATIONAL_NATURAL_FREQUENCY_RAD_S;
    let k_yaw = v.inertia()[(2, 2)] * w * w;
    assert_close(d4[5], t / (0.25 * k_yaw), "rope-pull-4 yaw");
    assert_close(d5[5], t / (5.0 * k_yaw), "rope-pull-5 yaw");
    // The same pull moves the position of rope-pull-5 by nothing (it is a pure torque).
    assert!(Vector3::new(d5[0], d5[1], d5[2]).norm() < 1e-6);
}
