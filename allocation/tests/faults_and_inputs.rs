//! Run-time faults and bad input: the default vehicle still hovers and makes moderate
//! wrenches with one group failed (or one rotor); a non-finite wrench or a wrongly sized
//! output gives `InvalidInput` and leaves the output untouched; huge finite wrenches never
//! give a NaN speed; strategy names.

mod common;

use common::*;
use omav_allocation::{AllocError, Allocator, AllocatorSettings, Status, Strategy};
use omav_model::Vehicle;

#[test]
fn hovers_with_one_group_failed() {
    let v = Vehicle::bodie2019();
    for s in strategies() {
        for failed in 0..6 {
            let mut a = build(&v, s, 0.0);
            a.set_group_failed(failed, true).unwrap();
            let mut out = a.new_output();
            let tol = if s == Strategy::Osqp { 1e-2 } else { 1e-4 };
            for w in [
                [0.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0],
                [3.0, -2.0, v.weight_n() + 5.0, 0.3, -0.2, 0.1],
            ] {
                let info = a.allocate(&w, &mut out);
                if s == Strategy::Pinv {
                    // pinv ignores the saturation its clipping causes; it only must be safe.
                    assert!(info.status != Status::InvalidInput);
                    continue;
                }
                assert_eq!(
                    info.status,
                    Status::Solved,
                    "{} group {failed} failed: {info:?}",
                    s.name()
                );
                let err = max_abs_diff(&info.achieved_wrench, &w);
                assert!(
                    err <= tol,
                    "{} group {failed} failed: off by {err}",
                    s.name()
                );
                assert_eq!(out.rotor_speeds_rad_s[2 * failed], 0.0);
                assert_eq!(out.rotor_speeds_rad_s[2 * failed + 1], 0.0);
                assert_eq!(out.group_forces_n[2 * failed], 0.0);
            }
            // Repair: back to the full vehicle.
            a.set_group_failed(failed, false).unwrap();
            let info = a.allocate(&[0.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0], &mut out);
            assert_eq!(info.status, Status::Solved);
            assert!(out.rotor_speeds_rad_s[2 * failed] > 0.0);
        }
    }
}

#[test]
fn hovers_with_one_rotor_failed() {
    let v = Vehicle::bodie2019();
    for s in [Strategy::Realtime, Strategy::Clarabel] {
        if !s.available() {
            continue;
        }
        let mut a = build(&v, s, 0.0);
        a.set_rotor_failed(2, 1, true).unwrap();
        let mut out = a.new_output();
        let w = [0.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0];
        let info = a.allocate(&w, &mut out);
        assert_eq!(info.status, Status::Solved, "{}", s.name());
        assert!(max_abs_diff(&info.achieved_wrench, &w) <= 1e-4);
        assert_eq!(out.rotor_speeds_rad_s[5], 0.0);
        // The forward model agrees: the lone rotor's drag torque is allocated for.
        let made = v
            .body_wrench(&out.rotor_speeds_rad_s, &out.tilt_angles_rad)
            .unwrap();
        let made = made.to_vector();
        for k in 0..6 {
            assert!(
                (made[k] - w[k]).abs() <= 1e-4,
                "component {k}: {} vs {}",
                made[k],
                w[k]
            );
        }
    }
}

#[test]
fn non_finite_input_leaves_the_output_untouched() {
    let v = Vehicle::bodie2019();
    for s in strategies() {
        let mut a = build(&v, s, 0.004);
        let mut out = a.new_output();
        a.allocate(&[5.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0], &mut out);
        let before = out.clone();
        let tilts = a.problem().tilts_rad().to_vec();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for k in 0..6 {
                let mut w = [0.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0];
                w[k] = bad;
                let info = a.allocate(&w, &mut out);
                assert_eq!(info.status, Status::InvalidInput);
                assert_eq!(out, before);
                assert_eq!(a.problem().tilts_rad(), &tilts[..]);
            }
        }
        let mut small = a.new_output();
        small.rotor_speeds_rad_s.pop();
        let copy = small.clone();
        assert_eq!(
            a.allocate(&[0.0; 6], &mut small).status,
            Status::InvalidInput
        );
        assert_eq!(small, copy);
    }
}

#[test]
fn huge_wrenches_give_finite_commands() {
    let v = Vehicle::bodie2019();
    for s in strategies() {
        let mut a = build(&v, s, 0.0);
        let mut out = a.new_output();
        for w in [
            [1e12, -1e12, 1e12, 1e11, 1e11, -1e11],
            [1e300, 0.0, -1e300, 0.0, 1e300, 0.0],
        ] {
            let info = a.allocate(&w, &mut out);
            assert!(info.status != Status::InvalidInput, "{}", s.name());
            assert!(out.rotor_speeds_rad_s.iter().all(|x| x.is_finite()));
            assert!(out.tilt_angles_rad.iter().all(|x| x.is_finite()));
            assert!(a.problem().constraint_violation(&out.group_forces_n) <= 1e-6);
        }
    }
}

#[test]
fn strategies_by_name() {
    for s in Strategy::ALL {
        assert_eq!(Strategy::from_name(s.name()).unwrap(), s);
    }
    assert!(matches!(
        Strategy::from_name("simplex"),
        Err(AllocError::UnknownStrategy { .. })
    ));
    let v = Vehicle::bodie2019();
    if !Strategy::Osqp.available() {
        assert!(matches!(
            Strategy::Osqp.build(&v, &AllocatorSettings::default()),
            Err(AllocError::FeatureDisabled { .. })
        ));
    }
    let bad = AllocatorSettings {
        dt_s: -1.0,
        ..AllocatorSettings::default()
    };
    let err = Strategy::Realtime.build(&v, &bad).unwrap_err();
    assert!(err.to_string().contains("dt_s"), "{err}");
    let mut v0 = v.clone();
    v0.allocation.regularization = 0.0;
    assert!(matches!(
        Strategy::Realtime.build(&v0, &AllocatorSettings::default()),
        Err(AllocError::NeedsRegularization { .. })
    ));
    assert!(matches!(
        Strategy::Realtime
            .build(&v, &AllocatorSettings::default())
            .unwrap()
            .set_group_failed(6, true),
        Err(AllocError::GroupOutOfRange { index: 6, count: 6 })
    ));
}

/// The achieved wrench an allocation reports is what its rotor speeds and tilts make through
/// the model, whether it comes from `A y` (no rotor at a speed limit) or from the speeds
/// (some rotor clamped, a rotor failed): hover, moderate and saturated wrenches, with and
/// without the rate limit, on every vehicle geometry of the tests.
#[test]
fn achieved_wrench_is_what_the_rotors_make() {
    let mut vehicles = vec![Vehicle::bodie2019()];
    for name in ["quad_tilt_arms", "hexa_fixed_tilt", "octo_tilt_rotor"] {
        vehicles.push(vehicle(name));
    }
    let mut rng = Lcg(29);
    let mut clamped_calls = 0;
    for v in &vehicles {
        for s in [Strategy::Pinv, Strategy::Realtime, Strategy::Clarabel] {
            for dt in [0.0, v.control_period_s()] {
                for fault in [None, Some(0)] {
                    let mut a = build(v, s, dt);
                    if let Some(r) = fault {
                        a.set_rotor_failed(0, r, true).unwrap();
                    }
                    let mut out = a.new_output();
                    for k in 0..60 {
                        let scale = [0.5, 8.0, 40.0, 150.0][k % 4];
                        let w = random_wrench(v, scale, &mut rng);
                        let info = a.allocate(&w, &mut out);
                        let made = v
                            .body_wrench(&out.rotor_speeds_rad_s, &out.tilt_angles_rad)
                            .unwrap();
                        let made = [
                            made.force.x,
                            made.force.y,
                            made.force.z,
                            made.torque.x,
                            made.torque.y,
                            made.torque.z,
                        ];
                        let err = max_abs_diff(&info.achieved_wrench, &made);
                        let size = made.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
                        assert!(
                            err <= 1e-9 * size,
                            "{} on {}, dt {dt}, fault {fault:?}: achieved {:?}, rotors make \
                             {made:?}",
                            s.name(),
                            v.name,
                            info.achieved_wrench
                        );
                        let unallocated: Vec<f64> =
                            (0..6).map(|j| w[j] - info.achieved_wrench[j]).collect();
                        assert_eq!(unallocated, info.unallocated_wrench.to_vec());
                        if out
                            .rotor_speeds_rad_s
                            .iter()
                            .zip(v.arms.iter().flat_map(|a| a.rotors.iter()))
                            .any(|(&s, r)| s == r.speed_min_rad_s || s == r.speed_max_rad_s)
                        {
                            clamped_calls += 1;
                        }
                    }
                }
            }
        }
    }
    // Both read-outs were exercised.
    assert!(
        clamped_calls > 100,
        "only {clamped_calls} calls clamped a rotor"
    );
}

/// `reset` starts `realtime` over: the warm start from the previous solution is dropped, so a
/// call after a reset takes the steps of the first call on the same problem (the benchmark's
/// worst-case replay relies on it).
#[test]
fn realtime_reset_forgets_the_warm_start() {
    let v = Vehicle::bodie2019();
    let mut a = build(&v, Strategy::Realtime, 0.0);
    let mut out = a.new_output();
    let w = [90.0, -60.0, v.weight_n() + 40.0, 6.0, -4.0, 3.0];
    let tilts = a.problem().tilts_rad().to_vec();
    let cold = a.allocate(&w, &mut out);
    assert!(cold.active && cold.iterations >= 3, "{cold:?}");
    let warm = a.allocate(&w, &mut out);
    assert!(warm.iterations < cold.iterations, "{warm:?} vs {cold:?}");
    a.reset(&tilts).unwrap();
    let again = a.allocate(&w, &mut out);
    assert_eq!(again.iterations, cold.iterations);
    assert_eq!(again.objective.to_bits(), cold.objective.to_bits());
}
