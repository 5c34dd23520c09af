//! The momentum observer of eq. (2)-(3): a constant external wrench from the start must be
//! tracked as `1 - exp(-K_I t)` at every sample to 1e-6 of the step (noise-free), at
//! `K_I dt` of 0.01 and 0.5, on every axis; a correct model in free flight (closed-loop
//! tracking of a moving, rotating trajectory) must estimate zero; and a torque-free tumble
//! about a non-principal axis must estimate zero torque, which needs the `w x J w` term (the
//! momentum itself changes by about 0.5 N m worth in the body frame).

mod common;

use common::Plant;
use omav_impedance::{
    EstimatorConfig, EstimatorStatus, ImpedanceConfig, ImpedanceController, Setpoint,
    WrenchEstimator,
};
use omav_model::nalgebra::{Matrix3, Vector3, Vector6};
use omav_model::so3::exp_so3;
use omav_model::{RigidBody, Vehicle, Wrench};

fn paper_body() -> RigidBody {
    RigidBody::of(&Vehicle::bodie2019())
}

/// Force step along world axis `i`, hovering level (the actuators make exactly the weight):
/// `v_b(t) = F t / m` exactly, so the only question is the observer's discretization.
#[test]
fn force_step_follows_first_order_response_exactly() {
    let body = paper_body();
    for gain in [1.0, 7.0] {
        for kdt in [0.01, 0.5] {
            let dt = kdt / gain;
            for i in 0..3 {
                let mut est = WrenchEstimator::new(
                    &body,
                    &EstimatorConfig {
                        gain_per_s: [gain; 6],
                    },
                )
                .unwrap();
                let f = 12.5;
                let hover = Wrench::new(
                    Vector3::new(0.0, 0.0, body.mass_kg * 9.81),
                    Vector3::zeros(),
                );
                let r = Matrix3::identity();
                assert_eq!(
                    est.reset_at(&r, &Vector6::zeros()),
                    EstimatorStatus::Initialized
                );
                for k in 1..=(8.0 / kdt) as usize {
                    let t = k as f64 * dt;
                    let mut v = Vector6::zeros();
                    v[i] = f * t / body.mass_kg;
                    let out = est.update(dt, &r, &v, &hover);
                    assert_eq!(out.status, EstimatorStatus::Updated);
                    let want = f * (1.0 - (-gain * t).exp());
                    let got = out.wrench.to_vector();
                    for j in 0..6 {
                        let expect = if j == i { want } else { 0.0 };
                        assert!(
                            (got[j] - expect).abs() <= 1e-6 * f,
                            "K {gain} K dt {kdt} axis {i} t {t}: component {j} is {} not {expect}",
                            got[j]
                        );
                    }
                }
            }
        }
    }
}

/// Torque step about body axis `i` (principal, so `w x J w = 0`) in zero gravity: the body
/// spins up about a fixed axis, `w(t) = T t / J_ii`.
#[test]
fn torque_step_follows_first_order_response_exactly() {
    let mut body = paper_body();
    body.gravity_m_s2 = 0.0;
    for kdt in [0.01, 0.5] {
        let dt = kdt; // K_I = 1/s
        for i in 0..3 {
            let mut est = WrenchEstimator::new(&body, &EstimatorConfig::default()).unwrap();
            let torque = 0.8;
            let j = body.inertia_kg_m2[(i, i)];
            est.reset_at(&Matrix3::identity(), &Vector6::zeros());
            for k in 1..=(8.0 / kdt) as usize {
                let t = k as f64 * dt;
                let mut axis = Vector3::zeros();
                axis[i] = 1.0;
                let r = exp_so3(&(axis * (0.5 * torque * t * t / j)));
                let mut v = Vector6::zeros();
                v[3 + i] = torque * t / j;
                let out = est.update(dt, &r, &v, &Wrench::default());
                let want = torque * (1.0 - (-t).exp());
                let got = out.wrench.to_vector();
                for c in 0..6 {
                    let expect = if c == 3 + i { want } else { 0.0 };
                    assert!(
                        (got[c] - expect).abs() <= 1e-6 * torque,
                        "K dt {kdt} axis {i} t {t}: component {c} is {} not {expect}",
                        got[c]
                    );
                }
            }
        }
    }
}

/// Forward Euler's pole would be `1 - K dt`; at `K dt = 0.5` the first sample would read 0.5
/// of the step instead of `1 - exp(-0.5)` = 0.393. Pin the exact value.
#[test]
fn first_sample_uses_exact_pole() {
    let body = paper_body();
    let mut est = WrenchEstimator::new(&body, &EstimatorConfig::default()).unwrap();
    let hover = Wrench::new(
        Vector3::new(0.0, 0.0, body.mass_kg * 9.81),
        Vector3::zeros(),
    );
    est.reset_at(&Matrix3::identity(), &Vector6::zeros());
    let v = Vector6::new(2.0 * 0.5 / body.mass_kg, 0.0, 0.0, 0.0, 0.0, 0.0);
    let out = est.update(0.5, &Matrix3::identity(), &v, &hover);
    assert!((out.wrench.force.x - 2.0 * (1.0 - (-0.5f64).exp())).abs() < 1e-12);
}

/// The first sample only sets the baseline: a vehicle already moving at start reads zero.
#[test]
fn initial_momentum_is_subtracted() {
    let body = paper_body();
    let mut est = WrenchEstimator::new(&body, &EstimatorConfig::default()).unwrap();
    let r = exp_so3(&Vector3::new(0.1, 0.2, 0.3));
    let v = Vector6::new(3.0, -1.0, 0.5, 0.0, 0.0, 0.0);
    let gravity = body.gravity_vector(&r);
    let out = est.update(0.004, &r, &v, &Wrench::from_vector(&gravity));
    assert_eq!(out.status, EstimatorStatus::Initialized);
    // Constant world velocity under exact gravity compensation: nothing external.
    for _ in 0..100 {
        let out = est.update(0.004, &r, &v, &Wrench::from_vector(&gravity));
        assert!(out.wrench.to_vector().norm() < 1e-9, "{:?}", out.wrench);
    }
    // After a reset, the same holds from a new baseline.
    est.reset();
    assert_eq!(
        est.update(0.004, &r, &v, &Wrench::default()).status,
        EstimatorStatus::Initialized
    );
}

/// Torque-free tumble about a non-principal axis, in free fall (no actuator wrench): the
/// angular velocity precesses in the body frame, `J w` changes, and only the gyroscopic term
/// explains it. Checked for the paper's diagonal inertia and a non-diagonal one.
#[test]
#[allow(clippy::print_stderr)] // reports the residual
fn torque_free_tumble_estimates_zero_torque() {
    let inertias = [
        Matrix3::new(0.10, 0.0, 0.0, 0.0, 0.10, 0.0, 0.0, 0.0, 0.18),
        Matrix3::new(0.1, 0.01, -0.02, 0.01, 0.12, 0.005, -0.02, 0.005, 0.18),
    ];
    for j in inertias {
        let body = RigidBody {
            mass_kg: 4.75,
            inertia_kg_m2: j,
            gravity_m_s2: 9.81,
        };
        let mut plant = Plant::at_rest(
            body,
            Vector3::zeros(),
            exp_so3(&Vector3::new(0.2, 0.1, -0.3)),
        );
        plant.velocity = Vector6::new(0.5, -0.3, 1.0, 2.0, -1.0, 3.0);
        let mut est = WrenchEstimator::new(&body, &EstimatorConfig::default()).unwrap();
        let dt = 0.004;
        let sub = 40;
        est.reset_at(&plant.attitude, &plant.velocity);
        let mut worst_torque: f64 = 0.0;
        let mut worst_force: f64 = 0.0;
        let mut gyro: f64 = 0.0;
        for _ in 0..1250 {
            for _ in 0..sub {
                plant.step(dt / sub as f64, |_| Vector6::zeros());
            }
            let out = est.update(dt, &plant.attitude, &plant.velocity, &Wrench::default());
            worst_torque = worst_torque.max(out.wrench.torque.norm());
            worst_force = worst_force.max(out.wrench.force.norm());
            let w = Vector3::new(plant.velocity[3], plant.velocity[4], plant.velocity[5]);
            gyro = gyro.max(w.cross(&(j * w)).norm());
        }
        eprintln!(
            "tumble: |w x J w| up to {gyro:.3} N m; estimate up to {worst_torque:.2e} N m, {worst_force:.2e} N"
        );
        assert!(gyro > 0.2, "the tumble must exercise the gyroscopic term");
        // Trapezoid residual, order dt^2 |(w x J w)''| / 12: a bound of about 1e-5 N m here (measured 2e-6).
        assert!(worst_torque < 1e-4, "torque estimate {worst_torque} N m");
        assert!(worst_force < 1e-6, "force estimate {worst_force} N");
    }
}

/// Closed-loop free flight along a moving, rotating trajectory at 250 Hz with the actuator
/// wrench held between ticks, exactly as the estimator assumes: the estimate must stay at
/// zero up to the trapezoid residual (order dt^2 |(R f_a)''| / 12, a bound of about 1e-4 N here; measured 1e-5 N).
#[test]
#[allow(clippy::print_stderr)] // reports the residual
fn free_flight_with_correct_model_estimates_zero() {
    let config = ImpedanceConfig::preset("tof-servoing").unwrap();
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let body = RigidBody::of(&vehicle);
    let mut ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
    let mut est = WrenchEstimator::from_vehicle(&vehicle, &config.estimator).unwrap();
    let a = Vector3::new(0.2, -0.1, 0.4);
    let reference = |t: f64| Setpoint {
        position_m: Vector3::new(0.5 * t.cos(), 0.5 * t.sin(), 1.0),
        velocity_m_s: Vector3::new(-0.5 * t.sin(), 0.5 * t.cos(), 0.0),
        acceleration_m_s2: Vector3::new(-0.5 * t.cos(), -0.5 * t.sin(), 0.0),
        attitude: exp_so3(&(a * (0.5 * t.sin()))),
        angular_velocity_rad_s: a * (0.5 * t.cos()),
        angular_acceleration_rad_s2: a * (-0.5 * t.sin()),
    };
    // Start off the trajectory so the controller works.
    let mut plant = Plant::at_rest(body, Vector3::new(0.3, -0.2, 0.8), Matrix3::identity());
    let dt = 0.004;
    let sub = 8;
    let mut tau_a = ctrl.last_wrench();
    let mut worst_f: f64 = 0.0;
    let mut worst_t: f64 = 0.0;
    for k in 0..2500 {
        let t = k as f64 * dt;
        let s = plant.state();
        let e = est.update(dt, &s.attitude, &s.velocity(), &tau_a);
        assert!(e.status.is_ok());
        worst_f = worst_f.max(e.wrench.force.norm());
        worst_t = worst_t.max(e.wrench.torque.norm());
        let out = ctrl.update(&s, &reference(t), &e.wrench);
        tau_a = out.wrench;
        let held = tau_a.to_vector();
        for _ in 0..sub {
            plant.step(dt / sub as f64, |_| held);
        }
    }
    eprintln!("free flight: estimate up to {worst_f:.2e} N, {worst_t:.2e} N m");
    assert!(worst_f < 1e-3, "force estimate {worst_f} N");
    assert!(worst_t < 1e-4, "torque estimate {worst_t} N m");
}

/// Non-finite inputs and bad time steps hold the estimate and re-seed the baseline.
#[test]
fn bad_inputs_hold_the_estimate() {
    let body = paper_body();
    let mut est = WrenchEstimator::new(&body, &EstimatorConfig::default()).unwrap();
    let hover = Wrench::new(
        Vector3::new(0.0, 0.0, body.mass_kg * 9.81),
        Vector3::zeros(),
    );
    let r = Matrix3::identity();
    est.reset_at(&r, &Vector6::zeros());
    let v = |t: f64| Vector6::new(5.0 * t / body.mass_kg, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut t = 0.0;
    for _ in 0..50 {
        t += 0.01;
        est.update(0.01, &r, &v(t), &hover);
    }
    let held = est.estimate();
    assert!(held.force.x > 1.0);
    let mut nan_v = v(t);
    nan_v[4] = f64::NAN;
    let out = est.update(0.01, &r, &nan_v, &hover);
    assert_eq!(out.status, EstimatorStatus::NonFiniteInput);
    assert_eq!(out.wrench, held);
    let bad_wrench = Wrench::new(Vector3::new(f64::INFINITY, 0.0, 0.0), Vector3::zeros());
    assert_eq!(
        est.update(0.01, &r, &v(t), &bad_wrench).status,
        EstimatorStatus::NonFiniteInput
    );
    for dt in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        let out = est.update(dt, &r, &v(t), &hover);
        assert_eq!(out.status, EstimatorStatus::InvalidTimeStep);
        assert_eq!(out.wrench, held);
        assert!(out.wrench.is_finite());
    }
    let mut bad_r = r;
    bad_r[(0, 0)] = f64::NAN;
    assert_eq!(
        est.update(0.01, &bad_r, &v(t), &hover).status,
        EstimatorStatus::NonFiniteInput
    );
    // Time went on during the gap; the next good sample only re-seeds, then tracking resumes.
    t += 0.05;
    assert_eq!(
        est.update(0.01, &r, &v(t), &hover).status,
        EstimatorStatus::Initialized
    );
    assert_eq!(est.estimate(), held);
    t += 0.01;
    let out = est.update(0.01, &r, &v(t), &hover);
    assert_eq!(out.status, EstimatorStatus::Updated);
    // Moving on toward 5 N from the held value.
    assert!(out.wrench.force.x > held.force.x && out.wrench.force.x < 5.0);
    // Huge but finite inputs: overflow is caught, the estimate stays finite.
    let huge = Vector6::new(1e306, 0.0, 0.0, 1e306, 0.0, 0.0);
    let out = est.update(1e-300, &r, &huge, &hover);
    assert!(out.wrench.is_finite(), "{:?}", out.wrench);
}

#[test]
fn rejects_bad_gains() {
    let body = paper_body();
    for bad in [0.0, -1.0, f64::NAN] {
        let mut cfg = EstimatorConfig::default();
        cfg.gain_per_s[4] = bad;
        let err = WrenchEstimator::new(&body, &cfg).unwrap_err();
        assert!(err.to_string().contains("estimator.gain_per_s[4]"), "{err}");
    }
}
