//! The controller against its ideal: with the plant exactly eq. (1) (RK4, 1 ms, the control law
//! evaluated at every stage so it acts in continuous time) and a perfect estimate
//! `tau_e^ = tau_e`, the response to a step external wrench along each tool axis must be the
//! analytic solution of eq. (4), `M_v x'' + D_v x' + K_v x = tau_e` with
//! `M_v = Lambda_b M`, `D_v = Lambda_b 2 zeta w M`, `K_v = Lambda_b w^2 M`, i.e.
//! `x(t) = s(t) (Lambda_b M)^-1 tau_e / w^2` with `s` the unit step response, to within 1% of
//! its peak, for multipliers 0.1, 0.25, 1, 5 on the pushed axis (5 on the others), `phi_t` of
//! 30 and 90 deg, and damping ratios 0.7 and 1. Rotations stay about a fixed axis, where the
//! log-map error is exact, so the comparison holds for large angles too. A sampled-data run
//! (1 kHz and 250 Hz zero-order hold) shows what discretization costs, and a tracking run shows that the
//! desired-acceleration feed-forward makes tracking exact.

mod common;

use common::{Plant, stack, unit_step};
use omav_impedance::{BodyState, GainConfig, ImpedanceConfig, ImpedanceController, Setpoint};
use omav_model::nalgebra::{Matrix3, Vector3, Vector6};
use omav_model::so3::{attitude_error_log, exp_so3, log_so3};
use omav_model::{RigidBody, Vehicle, Wrench};

const W_TRANS: f64 = 3.0;
const W_ROT: f64 = 6.0;

fn setup(phi_deg: f64, axis: usize, lambda: f64, zeta: f64) -> (Vehicle, ImpedanceController) {
    let mut vehicle = Vehicle::bodie2019();
    let mut mult = [5.0; 6];
    mult[axis] = lambda;
    let config = ImpedanceConfig {
        phi_t_rad: phi_deg.to_radians(),
        mass_multipliers: [mult[0], mult[1], mult[2]],
        inertia_multipliers: [mult[3], mult[4], mult[5]],
        gains: GainConfig {
            natural_frequency_rad_s: [W_TRANS, W_TRANS, W_TRANS, W_ROT, W_ROT, W_ROT],
            damping_ratio: [zeta; 6],
            ..GainConfig::default()
        },
        ..ImpedanceConfig::default()
    };
    config.apply_tool_angle(&mut vehicle);
    let ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
    (vehicle, ctrl)
}

/// The analytic direction `(Lambda_b M)^-1 tau_e / w^2` for each block, computed here from the
/// geometry, independently of the controller.
fn analytic_final(
    vehicle: &Vehicle,
    axis: usize,
    lambda: f64,
    tau_e: &Vector6<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let r_bt = vehicle.tool_rotation_body();
    let mut mult = [5.0; 6];
    mult[axis] = lambda;
    let inv = |a: f64, b: f64, c: f64| {
        r_bt * Matrix3::from_diagonal(&Vector3::new(1.0 / a, 1.0 / b, 1.0 / c)) * r_bt.transpose()
    };
    let f = Vector3::new(tau_e[0], tau_e[1], tau_e[2]);
    let t = Vector3::new(tau_e[3], tau_e[4], tau_e[5]);
    let xf = inv(mult[0], mult[1], mult[2]) * f / (vehicle.mass_kg * W_TRANS * W_TRANS);
    let j_inv = vehicle.inertia().try_inverse().unwrap();
    let xr = j_inv * inv(mult[3], mult[4], mult[5]) * t / (W_ROT * W_ROT);
    (xf, xr)
}

struct Run {
    worst_relative: f64,
    peak: f64,
}

/// Simulates the step response and returns the worst deviation from the analytic solution
/// relative to the analytic peak. `hold_s = None`: continuous control; `Some(h)`: the wrench
/// is computed every `h` s and held.
fn run(phi_deg: f64, axis: usize, lambda: f64, zeta: f64, hold_s: Option<f64>) -> Run {
    let (vehicle, mut ctrl) = setup(phi_deg, axis, lambda, zeta);
    let body = RigidBody::of(&vehicle);
    let p_d = Vector3::new(1.0, -2.0, 3.0);
    let r_d = exp_so3(&Vector3::new(0.3, -0.2, 0.5));
    let setpoint = Setpoint::hold(p_d, r_d);
    let r_bt = vehicle.tool_rotation_body();
    // Step along tool axis `axis % 3`, body frame: 10 N or 0.2 N m.
    let dir = r_bt.column(axis % 3).into_owned();
    let tau_e = if axis < 3 {
        stack(&(dir * 10.0), &Vector3::zeros())
    } else {
        stack(&Vector3::zeros(), &(dir * 0.2))
    };
    let (xf, xr) = analytic_final(&vehicle, axis, lambda, &tau_e);
    let estimate = Wrench::from_vector(&tau_e);
    let mut plant = Plant::at_rest(body, p_d, r_d);
    let dt = 1e-3;
    let t_end = 6.0;
    let steps = (t_end / dt) as usize;
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    let mut held = ctrl.update(&plant.state(), &setpoint, &estimate).wrench;
    let hold_every = hold_s.map(|h| (h / dt).round() as usize);
    for k in 0..steps {
        if let Some(n) = hold_every
            && k % n == 0
        {
            held = ctrl.update(&plant.state(), &setpoint, &estimate).wrench;
        }
        plant.step(dt, |s: &BodyState| {
            let tau_a = match hold_every {
                None => ctrl.update(s, &setpoint, &estimate).wrench,
                Some(_) => held,
            };
            tau_a.to_vector() + tau_e
        });
        let t = (k + 1) as f64 * dt;
        let s = plant.state();
        // Translational error in the (held) desired frame, rotational by the log map.
        let x_p = r_d.transpose() * (s.position_m - p_d);
        let x_r = log_so3(&(r_d.transpose() * s.attitude));
        let (want_p, want_r) = if axis < 3 {
            (xf * unit_step(t, W_TRANS, zeta), Vector3::zeros())
        } else {
            (Vector3::zeros(), xr * unit_step(t, W_ROT, zeta))
        };
        let want = if axis < 3 { want_p } else { want_r };
        // The off-block must stay zero: count its deviation against the same peak.
        let dev = (x_p - want_p).norm().max((x_r - want_r).norm());
        peak = peak.max(want.norm());
        worst = worst.max(dev);
    }
    Run {
        worst_relative: worst / peak,
        peak,
    }
}

#[test]
#[allow(clippy::print_stderr)] // reports the measured worst deviation
fn step_response_matches_eq4_for_every_axis_multiplier_and_tool_angle() {
    let mut worst: f64 = 0.0;
    let mut worst_case = (0.0, 0, 0.0, 0.0);
    for phi in [30.0, 90.0] {
        for axis in 0..6 {
            for lambda in [0.1, 0.25, 1.0, 5.0] {
                for zeta in [0.7, 1.0] {
                    let r = run(phi, axis, lambda, zeta, None);
                    assert!(r.peak > 1e-3, "peak {}", r.peak);
                    assert!(
                        r.worst_relative < 0.01,
                        "phi {phi} axis {axis} lambda {lambda} zeta {zeta}: deviation {} of peak",
                        r.worst_relative
                    );
                    if r.worst_relative > worst {
                        worst = r.worst_relative;
                        worst_case = (phi, axis, lambda, zeta);
                    }
                }
            }
        }
    }
    eprintln!(
        "continuous control: worst deviation from eq. (4) {worst:.3e} of peak at (phi, axis, lambda, zeta) = {worst_case:?}"
    );
}

#[test]
#[allow(clippy::print_stderr)] // reports the measured worst deviation
fn sampled_data_at_1khz_and_250hz_stays_within_one_percent() {
    for hold_s in [1e-3, 4e-3] {
        let mut worst: f64 = 0.0;
        for phi in [30.0, 90.0] {
            for axis in 0..6 {
                for lambda in [0.1, 0.25, 1.0, 5.0] {
                    let r = run(phi, axis, lambda, 0.7, Some(hold_s));
                    assert!(
                        r.worst_relative < 0.01,
                        "hold {hold_s} s phi {phi} axis {axis} lambda {lambda}: deviation {} of peak",
                        r.worst_relative
                    );
                    worst = worst.max(r.worst_relative);
                }
            }
        }
        eprintln!("zero-order hold {hold_s} s: worst deviation from eq. (4) {worst:.3e} of peak");
    }
}

/// A moving, rotating reference: with the feed-forward the vehicle started on it stays on it
/// (to integration accuracy); without the feed-forward it lags by centimetres.
#[test]
fn feed_forward_makes_tracking_exact() {
    let config = ImpedanceConfig::preset("push-and-slide").unwrap();
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let body = RigidBody::of(&vehicle);
    // p_d = circle of radius 0.5 m at 1 rad/s; R_d = exp(t^2/2 * a): angular velocity t a and
    // angular acceleration a about a fixed tilted axis (body frame of the desired attitude).
    let a = Vector3::new(0.1, -0.2, 0.3);
    let reference = |t: f64| Setpoint {
        position_m: Vector3::new(0.5 * t.cos(), 0.5 * t.sin(), 1.0 + 0.1 * t),
        velocity_m_s: Vector3::new(-0.5 * t.sin(), 0.5 * t.cos(), 0.1),
        acceleration_m_s2: Vector3::new(-0.5 * t.cos(), -0.5 * t.sin(), 0.0),
        attitude: exp_so3(&(a * (0.5 * t * t))),
        angular_velocity_rad_s: a * t,
        angular_acceleration_rad_s2: a,
    };
    for feed_forward in [true, false] {
        let mut ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
        let sp0 = reference(0.0);
        let mut plant = Plant::at_rest(body, sp0.position_m, sp0.attitude);
        plant.velocity = stack(
            &(sp0.attitude.transpose() * sp0.velocity_m_s),
            &sp0.angular_velocity_rad_s,
        );
        let dt = 1e-3;
        let mut worst_p: f64 = 0.0;
        let mut worst_r: f64 = 0.0;
        for k in 0..3000 {
            let t0 = k as f64 * dt;
            let mut stage = 0;
            plant.step(dt, |s: &BodyState| {
                // RK4 stage times: t0, t0 + dt/2, t0 + dt/2, t0 + dt.
                let ts = t0 + [0.0, 0.5, 0.5, 1.0][stage] * dt;
                stage += 1;
                let mut sp = reference(ts);
                if !feed_forward {
                    sp.acceleration_m_s2 = Vector3::zeros();
                    sp.angular_acceleration_rad_s2 = Vector3::zeros();
                }
                ctrl.update(s, &sp, &Wrench::default()).wrench.to_vector()
            });
            let sp = reference(t0 + dt);
            worst_p = worst_p.max((plant.position_m - sp.position_m).norm());
            worst_r = worst_r.max(attitude_error_log(&sp.attitude, &plant.attitude).norm());
        }
        if feed_forward {
            assert!(
                worst_p < 1e-8 && worst_r < 1e-8,
                "{worst_p} m, {worst_r} rad"
            );
        } else {
            assert!(
                worst_p > 1e-2,
                "without feed-forward the lag should show: {worst_p} m"
            );
        }
    }
}
