//! Benchmarks of the model's per-tick functions: the forward model and the dynamics terms.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Vector6};
use omav_model::{RigidBody, Vehicle};
use std::hint::black_box;

fn forward_model(c: &mut Criterion) {
    let v = Vehicle::bodie2019();
    let speeds = [600.0; 12];
    let tilts = [0.1, -0.2, 0.3, -0.1, 0.2, 0.0];
    c.bench_function("model/body_wrench", |b| {
        b.iter(|| v.body_wrench(black_box(&speeds), black_box(&tilts)))
    });
    let body = RigidBody::of(&v);
    let vel = Vector6::new(0.1, 0.2, -0.1, 0.3, -0.2, 0.5);
    c.bench_function("model/acceleration", |b| {
        b.iter(|| {
            body.acceleration(
                black_box(&Matrix3::identity()),
                black_box(&vel),
                black_box(&Vector6::zeros()),
            )
        })
    });
}

criterion_group!(benches, forward_model);
criterion_main!(benches);
