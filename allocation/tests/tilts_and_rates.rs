//! Tilt behaviour over consecutive steps: with the rate limit no tilt changes by more than
//! `rate dt`; tilts are continuous (no 2 pi jumps) when the lateral force turns round; a group
//! at zero force keeps its tilt.

mod common;

use common::*;
use omav_allocation::Allocator;
use omav_model::Vehicle;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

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
