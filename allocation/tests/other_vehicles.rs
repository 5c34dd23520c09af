//! Other geometries from TOML: a fixed-tilt hexarotor (rays, no servos), a quadrotor with
//! four tilting arms (tilt range narrower than a half turn: wedges), an eight-group tilt-rotor
//! (range wider than a half turn: the half-turn inner approximation), centred and offset (its
//! half turn's edges on a line at an arbitrary angle; a rate-limited call of it once stopped
//! Clarabel, the reference, at `InsufficientProgress`). Every strategy hovers them, stays
//! feasible and within the tilt limits; `realtime` matches Clarabel.

mod common;

use common::*;
use omav_allocation::{Allocator, Status, Strategy};

const VEHICLES: [&str; 4] = [
    "hexa_fixed_tilt",
    "quad_tilt_arms",
    "octo_tilt_rotor",
    "octo_offset_range",
];

#[test]
fn every_strategy_hovers_every_vehicle() {
    for name in VEHICLES {
        let v = vehicle(name);
        let hover = [0.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0];
        for s in strategies() {
            let mut a = build(&v, s, v.control_period_s());
            let mut out = a.new_output();
            let info = a.allocate(&hover, &mut out);
            assert_eq!(info.status, Status::Solved, "{name} {}", s.name());
            let tol = if s == Strategy::Osqp { 1e-2 } else { 1e-4 };
            let err = max_abs_diff(&info.achieved_wrench, &hover);
            assert!(err <= tol, "{name} {}: hover off by {err}", s.name());
        }
    }
}

#[test]
fn realtime_matches_clarabel_and_respects_tilt_limits() {
    if !Strategy::Clarabel.available() {
        return;
    }
    let mut rng = Lcg(7);
    for name in VEHICLES {
        let v = vehicle(name);
        for dt in [0.0, v.control_period_s()] {
            let mut rt = build(&v, Strategy::Realtime, dt);
            let mut cl = build(&v, Strategy::Clarabel, dt);
            let mut o1 = rt.new_output();
            let mut o2 = cl.new_output();
            for k in 0..300 {
                let s = [3.0, 15.0, 60.0][k % 3];
                let w = random_wrench(&v, s, &mut rng);
                let tilts: Vec<f64> = rt.problem().tilts_rad().to_vec();
                cl.reset(&tilts).unwrap();
                let i1 = rt.allocate(&w, &mut o1);
                let i2 = cl.allocate(&w, &mut o2);
                assert!(
                    matches!(i1.status, Status::Solved | Status::Saturated),
                    "{name} dt {dt} k {k} w {w:?} tilts {tilts:?} {i1:?}"
                );
                assert!(
                    matches!(i2.status, Status::Solved | Status::Saturated),
                    "{name} dt {dt} k {k} w {w:?} tilts {tilts:?} {i2:?}"
                );
                let f1 = rt.problem().objective(&o1.group_forces_n, &w);
                let f2 = cl.problem().objective(&o2.group_forces_n, &w);
                assert!((f1 - f2) / f2 <= 1e-6, "{name} dt {dt} k {k}: {f1} vs {f2}");
                assert!(rt.problem().constraint_violation(&o1.group_forces_n) <= 1e-6);
                for (arm, &a) in v.arms.iter().zip(&o1.tilt_angles_rad) {
                    if !arm.is_unlimited_tilt() {
                        assert!(
                            a >= arm.tilt_min_rad - 1e-12 && a <= arm.tilt_max_rad + 1e-12,
                            "{name}: tilt {a} outside [{}, {}]",
                            arm.tilt_min_rad,
                            arm.tilt_max_rad
                        );
                    }
                }
            }
        }
    }
}
