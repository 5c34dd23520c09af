//! Tilt behaviour over consecutive steps: with the rate limit no tilt changes by more than
//! `rate dt`; tilts are continuous (no 2 pi jumps) when the lateral force turns round; a group
//! at zero force keeps its tilt.

mod common;

use common::*;
use omav_allocation::Allocator;
use omav_model::Vehicle;
use proptest::prelude::*;

proptest! {
    #![proptest_config(proptest_config(40))]

    #[test]
    fn rate_limit_holds_over_consecutive_calls(
        seq in proptest::collection::vec(proptest::collection::vec(-1.0..1.0f64, 6), 30),
        scale in prop_oneof![Just(10.0), Just(40.0), Just(200.0)],
    ) {
        let v = Vehicle::bodie2019();
        let dt = v.control_period_s();
        for s in strategies() {
            let mut a = build(&v, s, dt);
            let mut out = a.new_output();
            let mut prev = a.problem().tilts_rad().to_vec();
            for d in &seq {
                let w = [d[0] * scale, d[1] * scale, 46.6 + d[2] * scale,
                         0.1 * d[3] * scale, 0.1 * d[4] * scale, 0.1 * d[5] * scale];
                a.allocate(&w, &mut out);
                for (i, (&p, &t)) in prev.iter().zip(&out.tilt_angles_rad).enumerate() {
                    let lim = v.arms[i].tilt_rate_max_rad_s * dt;
                    prop_assert!((t - p).abs() <= lim + 1e-12,
                        "{}: group {i} moved {} > {lim}", s.name(), (t - p).abs());
                }
                prev.copy_from_slice(&out.tilt_angles_rad);
            }
        }
    }
}

#[test]
fn tilts_are_continuous_when_the_force_turns_round() {
    let v = Vehicle::bodie2019();
    for s in strategies() {
        let mut a = build(&v, s, 0.0);
        let mut out = a.new_output();
        let mut prev = out.tilt_angles_rad.clone();
        // A lateral force turning twice round: the groups' thrust directions turn with it.
        for k in 0..=400 {
            let phi = k as f64 * 4.0 * std::f64::consts::PI / 400.0;
            let w = [
                25.0 * phi.cos(),
                25.0 * phi.sin(),
                v.weight_n(),
                0.0,
                0.0,
                0.0,
            ];
            a.allocate(&w, &mut out);
            // The first step tilts from rest; after it the force turns 0.03 rad per step.
            for (p, t) in prev.iter().zip(&out.tilt_angles_rad) {
                assert!(
                    k == 0 || (t - p).abs() < 0.5,
                    "{}: jump from {p} to {t}",
                    s.name()
                );
            }
            prev.copy_from_slice(&out.tilt_angles_rad);
        }
    }
}

#[test]
fn zero_force_keeps_the_previous_tilt() {
    let v = Vehicle::bodie2019();
    for s in strategies() {
        let mut a = build(&v, s, 0.0);
        let mut out = a.new_output();
        a.allocate(&[20.0, 0.0, v.weight_n(), 0.0, 0.0, 0.0], &mut out);
        let tilted = out.tilt_angles_rad.clone();
        assert!(tilted.iter().any(|t| t.abs() > 0.1));
        a.allocate(&[0.0; 6], &mut out);
        for (p, t) in tilted.iter().zip(&out.tilt_angles_rad) {
            assert!((p - t).abs() < 1e-9, "{}: {p} -> {t}", s.name());
        }
        // Idle speed, not zero, for running rotors.
        for (sp, r) in out
            .rotor_speeds_rad_s
            .iter()
            .zip(v.arms.iter().flat_map(|a| &a.rotors))
        {
            assert_eq!(*sp, r.speed_min_rad_s);
        }
    }
}

/// The reported tilt points the way the group's force does, every step, for every strategy:
/// on the quadrotor whose servos stop at +-1 rad, a trajectory that drives the tilts into the
/// end stops at the rate limit (the tilt once jumped to the far end of its rate window when
/// rounding put it a hair past the stop, leaving tilt and force a rate step apart).
#[test]
fn tilt_follows_the_force_at_the_end_stops() {
    let v = vehicle("quad_tilt_arms");
    let dt = v.control_period_s();
    let mg = v.weight_n();
    for s in strategies() {
        let mut a = build(&v, s, dt);
        let mut out = a.new_output();
        let mut at_stop = 0;
        for k in 0..5000 {
            let t = k as f64 * dt;
            // A lateral push of 20 N from 12 s on: the tilts run into their stops.
            let push = if t > 12.0 { 20.0 } else { 0.0 };
            let w = [
                4.0 * (0.5 * t).sin() + push,
                3.0 * (0.31 * t).cos(),
                mg + 3.0 * (0.7 * t).sin(),
                0.4 * (1.1 * t).sin(),
                0.3 * (0.9 * t).cos(),
                0.2 * (0.4 * t).sin(),
            ];
            a.allocate(&w, &mut out);
            for (i, arm) in v.arms.iter().enumerate() {
                let x = [out.group_forces_n[2 * i], out.group_forces_n[2 * i + 1]];
                if (out.tilt_angles_rad[i] - arm.tilt_max_rad).abs() < 1e-9
                    || (out.tilt_angles_rad[i] - arm.tilt_min_rad).abs() < 1e-9
                {
                    at_stop += 1;
                }
                let f = x[0].hypot(x[1]);
                let tilt = out.tilt_angles_rad[i];
                assert!(
                    tilt >= arm.tilt_min_rad - 1e-12 && tilt <= arm.tilt_max_rad + 1e-12,
                    "{} step {k}: group {i} tilt {tilt} outside its range",
                    s.name()
                );
                if f > 1e-3 {
                    let off = (tilt.sin() - x[0] / f).hypot(tilt.cos() - x[1] / f);
                    assert!(
                        off <= 1e-6,
                        "{} step {k}: group {i} tilt {tilt} is {off} off its force {x:?}",
                        s.name()
                    );
                }
            }
        }
        assert!(
            at_stop > 500,
            "{}: the stops were reached {at_stop} times",
            s.name()
        );
    }
}
