//! The per-tick calls allocate nothing: a counting global allocator sees zero allocations over
//! many estimator and controller steps, including every fallback path (non-finite state,
//! set point, estimate, time step). One test in this binary, so no other test allocates
//! concurrently.

use omav_impedance::{BodyState, ImpedanceConfig, ImpedanceController, Setpoint, WrenchEstimator};
use omav_model::nalgebra::{Matrix3, Vector3};
use omav_model::so3::exp_so3;
use omav_model::{Vehicle, Wrench};
use omav_test_support::{CountingAllocator, count_allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn estimator_and_controller_steps_allocate_nothing() {
    let config = ImpedanceConfig::preset("tof-servoing").unwrap();
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let mut est = WrenchEstimator::from_vehicle(&vehicle, &config.estimator).unwrap();
    let mut ctrl = ImpedanceController::new(&vehicle, &config).unwrap();
    let sp = Setpoint::hold(Vector3::new(0.0, 0.0, 1.0), Matrix3::identity());
    let mut tau_a = ctrl.last_wrench();

    let mut sum = 0.0;
    let allocations = count_allocations(|| {
        for k in 0..2000 {
            let t = f64::from(k) * 0.004;
            let mut s = BodyState::at_rest(
                Vector3::new(0.1 * t.sin(), 0.0, 1.0),
                exp_so3(&Vector3::new(0.1 * t.cos(), 0.05, 0.2 * t.sin())),
            );
            s.velocity_body_m_s = Vector3::new(0.1 * t.cos(), 0.0, 0.0);
            s.angular_velocity_body_rad_s = Vector3::new(0.0, 0.1, 0.2 * t.cos());
            let mut sp_k = sp;
            let mut dt = 0.004;
            let mut est_in = None;
            match k % 100 {
                10 => s.position_m.x = f64::NAN,
                20 => sp_k.position_m.y = f64::INFINITY,
                30 => {
                    est_in = Some(Wrench::new(
                        Vector3::new(f64::NAN, 0.0, 0.0),
                        Vector3::zeros(),
                    ))
                }
                40 => dt = 0.0,
                50 => est.reset(),
                _ => {}
            }
            let e = est.update(dt, &s.attitude, &s.velocity(), &tau_a);
            let out = ctrl.update(&s, &sp_k, &est_in.unwrap_or(e.wrench));
            tau_a = out.wrench;
            sum += tau_a.force.z;
        }
    });
    assert!(sum.is_finite());
    assert_eq!(
        allocations, 0,
        "per-tick calls allocated {allocations} times"
    );
}
