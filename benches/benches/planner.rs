//! Benchmarks of the planner's per-tick update: a plain tick (evaluate the current segments),
//! a tick with a new estimate (gate, world transform, target, replan: the 5 Hz case), and the
//! pieces (one translation segment search, one target attitude).

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use omav_model::Vehicle;
use omav_planner::coverage::blocked_state;
use omav_planner::{
    Bounds, Command, ExactSurface, Kinematic, Phase, Planner, PlannerConfig, PlannerInput, Quintic,
    TargetConfig, VehicleState, tool_attitude,
};
use std::hint::black_box;

/// A planner sliding on a wall, its state and the time of its last tick.
fn sliding() -> (Planner, ExactSurface, VehicleState, f64) {
    let wall = ExactSurface::Plane {
        point_w_m: Vector3::new(1.5, 0.0, 0.0),
        normal_w: -Vector3::x(),
    };
    let start = VehicleState::level_at(Vector3::new(0.0, 0.0, 1.0));
    let mut p = Planner::new(PlannerConfig::default(), &Vehicle::bodie2019(), &start, 0.0).unwrap();
    p.command(Command::Approach {
        tool_goal_w_m: Vector3::new(1.1, 0.0, 1.0),
    });
    let mut state = start;
    let mut k = 0usize;
    loop {
        let t = k as f64 * 0.004;
        let estimate = if k.is_multiple_of(50) {
            wall.estimate(p.frames(), &state)
        } else {
            None
        };
        let sp = p
            .update(&PlannerInput {
                time_s: t,
                state,
                estimate,
                estimate_state: None,
                external_force_w_n: Vector3::zeros(),
            })
            .unwrap();
        state = blocked_state(&sp, &wall);
        k += 1;
        // Well into the slide, just after an estimate.
        if sp.phase == Phase::Slide && p.slide_path_m() > 0.2 && k % 50 == 1 {
            return (p, wall, state, t);
        }
        assert!(k < 100_000);
    }
}

fn update(c: &mut Criterion) {
    let (planner, wall, state, t) = sliding();
    let estimate = wall.estimate(planner.frames(), &state);
    let input = |e| PlannerInput {
        time_s: t + 0.004,
        state,
        estimate: e,
        estimate_state: None,
        external_force_w_n: Vector3::zeros(),
    };
    c.bench_function("planner/update_tick", |b| {
        b.iter_batched_ref(
            || planner.clone(),
            |p| p.update(black_box(&input(None))),
            BatchSize::SmallInput,
        )
    });
    c.bench_function("planner/update_tick_with_estimate", |b| {
        b.iter_batched_ref(
            || planner.clone(),
            |p| p.update(black_box(&input(estimate))),
            BatchSize::SmallInput,
        )
    });
    c.bench_function("planner/clone_only", |b| {
        b.iter_batched_ref(
            || planner.clone(),
            |p| black_box(p.phase()),
            BatchSize::SmallInput,
        )
    });
}

fn pieces(c: &mut Criterion) {
    let bounds = Bounds {
        velocity: 0.5,
        acceleration: 1.0,
        jerk: 5.0,
    };
    let start = Kinematic {
        position: Vector3::new(0.1, 0.2, 0.3),
        velocity: Vector3::new(0.1, -0.05, 0.0),
        acceleration: Vector3::new(0.0, 0.1, -0.1),
    };
    c.bench_function("planner/quintic_plan_1m", |b| {
        b.iter(|| {
            Quintic::plan(
                black_box(&start),
                black_box(&Vector3::new(1.0, 0.5, 0.8)),
                &Vector3::zeros(),
                &bounds,
                0.0,
            )
        })
    });
    let cfg = TargetConfig::default();
    let z = Vector3::new(0.1, 0.05, 0.99).normalize();
    c.bench_function("planner/tool_attitude_near_vertical", |b| {
        b.iter(|| tool_attitude(black_box(&z), black_box(&Vector3::y()), &cfg))
    });
}

criterion_group!(benches, update, pieces);
criterion_main!(benches);
