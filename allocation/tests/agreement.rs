//! The exact strategies against each other on the reference problem (R1)-(R2): `realtime`
//! never worse than Clarabel by more than 1e-6 relative, both reproduce attainable wrenches
//! to 1e-4 N, every strategy stays feasible to 1e-6 N with rotor speeds inside their limits,
//! and `realtime` passes a KKT check that needs no second solver.

mod common;

use common::*;
use omav_allocation::{Allocator, AnyAllocator, Certificate, Status, Strategy};
use omav_model::Vehicle;
use proptest::prelude::*;

/// Relative objective gap `(f_rt - f_cl) / f_cl` allowed.
const GAP: f64 = 1e-6;
/// KKT tolerance: the relative residual of `ReferenceProblem::kkt_residual` (tangential
/// part of `-grad F` over the gradient's scale), for solutions the primal method certifies
/// (`Certificate::DualGap`).
const KKT: f64 = 1e-6;

fn check_speeds(v: &Vehicle, speeds: &[f64]) {
    let mut k = 0;
    for arm in &v.arms {
        for r in &arm.rotors {
            let s = speeds[k];
            assert!(s.is_finite());
            assert!(
                s == 0.0 || (s >= r.speed_min_rad_s && s <= r.speed_max_rad_s),
                "rotor {k} speed {s}"
            );
            k += 1;
        }
    }
}

/// Runs realtime and clarabel on `w` from the same previous tilts; returns their objectives.
fn compare(
    v: &Vehicle,
    rt: &mut AnyAllocator,
    cl: &mut AnyAllocator,
    w: &[f64; 6],
    tilts: &[f64],
) -> (f64, f64) {
    rt.reset(tilts).unwrap();
    cl.reset(tilts).unwrap();
    let mut o1 = rt.new_output();
    let mut o2 = cl.new_output();
    let i1 = rt.allocate(w, &mut o1);
    let i2 = cl.allocate(w, &mut o2);
    assert!(
        matches!(i1.status, Status::Solved | Status::Saturated),
        "{:?} w {w:?} tilts {tilts:?} dt {}",
        i1,
        rt.problem().dt_s()
    );
    assert!(
        matches!(i2.status, Status::Solved | Status::Saturated),
        "{:?}",
        i2
    );
    let f1 = rt.problem().objective(&o1.group_forces_n, w);
    let f2 = cl.problem().objective(&o2.group_forces_n, w);
    for (a, o) in [(&*rt, &o1), (&*cl, &o2)] {
        let viol = a.problem().constraint_violation(&o.group_forces_n);
        assert!(viol <= 1e-6, "{} violates by {viol} N", a.name());
        check_speeds(v, &o.rotor_speeds_rad_s);
    }
    let kkt = rt.problem().kkt_residual(&o1.group_forces_n, w);
    match i1.certificate {
        Certificate::Unconstrained | Certificate::DualGap => {
            assert!(
                kkt <= KKT,
                "KKT residual {kkt} for {w:?} tilts {tilts:?} dt {} ({:?})",
                rt.problem().dt_s(),
                i1
            );
        }
        // The interior-point fallback stops strictly inside active cones, and the dual fallback
        // certifies the objective only: both are checked against Clarabel by the callers.
        Certificate::Barrier | Certificate::ObjectiveBound => {}
        Certificate::None => panic!("realtime left {w:?} uncertified: {i1:?}"),
    }
    (f1, f2)
}

proptest! {
    #![proptest_config(proptest_config(200))]

    #[test]
    fn feasible_wrenches_are_reproduced(
        forces in proptest::collection::vec(0.05..1.0f64, 6),
        angles in proptest::collection::vec(-1.0..1.0f64, 6),
    ) {
        let v = Vehicle::bodie2019();
        let w = feasible_wrench(&v, &forces, &angles);
        for s in [Strategy::Realtime, Strategy::Clarabel] {
            if !s.available() { continue; }
            let mut a = build(&v, s, 0.0);
            let mut out = a.new_output();
            let info = a.allocate(&w, &mut out);
            prop_assert_eq!(info.status, Status::Solved);
            if s == Strategy::Realtime {
                let kkt = a.problem().kkt_residual(&out.group_forces_n, &w);
                prop_assert!(
                    kkt <= KKT
                        || matches!(info.certificate, Certificate::Barrier | Certificate::ObjectiveBound),
                    "KKT {kkt}"
                );
            }
            // The solution's own wrench (idle thrust not added).
            let made = wrench_of(&v, &out.group_forces_n);
            let err = max_abs_diff(&made, &w);
            prop_assert!(err <= 1e-4, "{} misses a feasible wrench by {err}", s.name());
        }
    }

    #[test]
    fn realtime_matches_clarabel_everywhere(
        dir in proptest::collection::vec(-1.0..1.0f64, 6),
        scale in prop_oneof![Just(5.0), Just(30.0), Just(100.0), Just(1000.0)],
        tilts in proptest::collection::vec(-3.0..3.0f64, 6),
        dt in prop_oneof![Just(0.0), Just(0.004), Just(0.05)],
    ) {
        if !Strategy::Clarabel.available() { return Ok(()); }
        let v = Vehicle::bodie2019();
        let w = [dir[0] * scale, dir[1] * scale, 46.6 + dir[2] * scale,
                 dir[3] * scale * 0.1, dir[4] * scale * 0.1, dir[5] * scale * 0.1];
        let mut rt = build(&v, Strategy::Realtime, dt);
        let mut cl = build(&v, Strategy::Clarabel, dt);
        let (f1, f2) = compare(&v, &mut rt, &mut cl, &w, &tilts);
        prop_assert!((f1 - f2) / f2 <= GAP, "realtime {f1} vs clarabel {f2} for {w:?}");
    }

    #[test]
    fn every_strategy_stays_feasible(
        dir in proptest::collection::vec(-1.0..1.0f64, 6),
        scale in prop_oneof![Just(10.0), Just(60.0), Just(300.0)],
    ) {
        let v = Vehicle::bodie2019();
        let w = [dir[0] * scale, dir[1] * scale, dir[2] * scale,
                 dir[3] * scale * 0.1, dir[4] * scale * 0.1, dir[5] * scale * 0.1];
        for s in strategies() {
            for dt in [0.0, 0.004] {
                let mut a = build(&v, s, dt);
                let mut out = a.new_output();
                for _ in 0..3 {
                    let info = a.allocate(&w, &mut out);
                    prop_assert!(info.status != Status::InvalidInput);
                    let viol = a.problem().constraint_violation(&out.group_forces_n);
                    prop_assert!(viol <= 1e-6, "{} violates by {viol}", s.name());
                    check_speeds(&v, &out.rotor_speeds_rad_s);
                }
            }
        }
    }
}

/// Degenerate cases: zero wrench (every group at zero force), far outside the attainable set
/// (every group at its limit), pure torque, and exactly the hover.
#[test]
fn degenerate_wrenches() {
    if !Strategy::Clarabel.available() {
        return;
    }
    let v = Vehicle::bodie2019();
    let cases = [
        [0.0; 6],
        [0.0, 0.0, -50.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1e4, 0.0, 0.0, 0.0],
        [1e4, -1e4, 1e4, 1e3, -1e3, 1e3],
        [0.0, 0.0, 0.0, 0.0, 0.0, 50.0],
        [0.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0],
        [200.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ];
    for dt in [0.0, 0.004] {
        let mut rt = build(&v, Strategy::Realtime, dt);
        let mut cl = build(&v, Strategy::Clarabel, dt);
        for w in &cases {
            let (f1, f2) = compare(&v, &mut rt, &mut cl, w, &[0.0; 6]);
            assert!(f1 - f2 <= GAP * f2.abs() + 1e-12, "{w:?}: {f1} vs {f2}");
        }
    }
}
