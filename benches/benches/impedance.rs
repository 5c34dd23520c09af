//! Benchmarks of the impedance crate's per-tick calls: one estimator step, one controller step,
//! and the two together (the control loop's share; target <= 1 us together). Inputs are a
//! seeded sequence of states along a moving, rotating trajectory with the `tof-servoing` preset
//! (tool at 30 deg, so every rotation is non-trivial).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Vector3, Vector6};
use omav_impedance::{BodyState, ImpedanceConfig, ImpedanceController, Setpoint, WrenchEstimator};
use omav_model::so3::exp_so3;
use omav_model::{Vehicle, Wrench};
use std::hint::black_box;

fn inputs() -> Vec<(BodyState, Setpoint)> {
    (0..256)
        .map(|k| {
            let t = f64::from(k) * 0.004;
            let state = BodyState {
                position_m: Vector3::new(0.5 * t.cos(), 0.5 * t.sin(), 1.0 + 0.01 * t),
                attitude: exp_so3(&Vector3::new(0.1 * t.sin(), 0.2, 0.3 * t.cos())),
                velocity_body_m_s: Vector3::new(-0.5 * t.sin(), 0.5 * t.cos(), 0.01),
                angular_velocity_body_rad_s: Vector3::new(0.1 * t.cos(), -0.05, 0.3 * t.sin()),
            };
            let mut sp = Setpoint::hold(
                Vector3::new(0.5 * t.cos(), 0.5 * t.sin(), 1.0),
                exp_so3(&Vector3::new(0.0, 0.2, 0.3 * t.cos())),
            );
            sp.velocity_m_s = Vector3::new(-0.5 * t.sin(), 0.5 * t.cos(), 0.0);
            sp.acceleration_m_s2 = Vector3::new(-0.5 * t.cos(), -0.5 * t.sin(), 0.0);
            sp.angular_velocity_rad_s = Vector3::new(0.0, 0.0, -0.3 * t.sin());
            (state, sp)
        })
        .collect()
}

fn impedance(c: &mut Criterion) {
    let config = ImpedanceConfig::preset("tof-servoing").expect("preset");
    let mut vehicle = Vehicle::bodie2019();
    config.apply_tool_angle(&mut vehicle);
    let mut est = WrenchEstimator::from_vehicle(&vehicle, &config.estimator).expect("estimator");
    let mut ctrl = ImpedanceController::new(&vehicle, &config).expect("controller");
    let data = inputs();
    let velocities: Vec<Vector6<f64>> = data.iter().map(|(s, _)| s.velocity()).collect();
    let mut i = 0usize;
    let mut tau_a = ctrl.last_wrench();

    c.bench_function("impedance/estimator_step", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            let (s, _) = &data[i];
            est.update(
                black_box(0.004),
                &s.attitude,
                &velocities[i],
                black_box(&tau_a),
            )
        })
    });
    let estimate = Wrench::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.1, 0.0, -0.05));
    c.bench_function("impedance/controller_step", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            let (s, sp) = &data[i];
            ctrl.update(black_box(s), black_box(sp), black_box(&estimate))
        })
    });
    c.bench_function("impedance/estimator_plus_controller_step", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            let (s, sp) = &data[i];
            let e = est.update(black_box(0.004), &s.attitude, &velocities[i], &tau_a);
            let out = ctrl.update(black_box(s), black_box(sp), &e.wrench);
            tau_a = out.wrench;
            out
        })
    });
}

criterion_group!(benches, impedance);
criterion_main!(benches);
