//! Trajectories (eqs. (T1)-(T2)): on random start/goal pairs the sampled velocity,
//! acceleration and jerk never exceed their bounds (the durations come from certified upper
//! bounds, so a dense sampling must stay below them); replanning from a moving state keeps
//! position, velocity and acceleration (and attitude, rate and angular acceleration)
//! continuous; attitude segments from rest follow the SO(3) geodesic at a bounded rate.

use nalgebra::Vector3;
use omav_model::so3::{attitude_error_log, exp_so3, log_so3};
use omav_planner::{AttitudeSegment, AttitudeState, Bounds, Kinematic, LimitStatus, Quintic};
use proptest::prelude::*;

const B: Bounds = Bounds {
    velocity: 0.5,
    acceleration: 1.0,
    jerk: 5.0,
};
const TOL: f64 = 1e-9;

fn v3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

/// Largest sampled |v|, |a|, |j| over `[0, T]` at 4000 points.
fn sampled_peaks(q: &Quintic) -> (f64, f64, f64) {
    let n = 4000;
    let t_end = q.duration_s();
    let (mut v, mut a, mut j) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..=n {
        let t = t_end * i as f64 / n as f64;
        let k = q.state(t);
        v = v.max(k.velocity.norm());
        a = a.max(k.acceleration.norm());
        j = j.max(q.jerk(t).norm());
    }
    (v, a, j)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn rest_to_rest_within_bounds(p0 in v3(3.0), p1 in v3(3.0)) {
        let (q, status) = Quintic::plan(&Kinematic::at_rest(p0), &p1, &Vector3::zeros(), &B, 0.0);
        prop_assert_eq!(status, LimitStatus::Within);
        let (v, a, j) = sampled_peaks(&q);
        prop_assert!(v <= B.velocity * (1.0 + TOL), "v {}", v);
        prop_assert!(a <= B.acceleration * (1.0 + TOL), "a {}", a);
        prop_assert!(j <= B.jerk * (1.0 + TOL), "j {}", j);
        let end = q.state(q.duration_s());
        prop_assert!((end.position - p1).norm() < 1e-9);
        prop_assert!(end.velocity.norm() < 1e-9 && end.acceleration.norm() < 1e-9);
        // Not wastefully slow: some bound is nearly reached (the certificate is within 1 %).
        let d = (p1 - p0).norm();
        if d > 0.05 {
            let r = (v / B.velocity).max(a / B.acceleration).max(j / B.jerk);
            prop_assert!(r > 0.97, "peak ratio {}", r);
        }
    }

    #[test]
    fn moving_start_within_bounds_when_reported(
        p0 in v3(2.0), p1 in v3(2.0), v0 in v3(0.25), a0 in v3(0.5), vf in v3(0.2),
    ) {
        let start = Kinematic { position: p0, velocity: v0, acceleration: a0 };
        let (q, status) = Quintic::plan(&start, &p1, &vf, &B, 0.0);
        let k = q.state(0.0);
        prop_assert!((k.position - p0).norm() < 1e-12);
        prop_assert!((k.velocity - v0).norm() < 1e-12);
        prop_assert!((k.acceleration - a0).norm() < 1e-12);
        let (v, a, j) = sampled_peaks(&q);
        let r = (v / B.velocity).max(a / B.acceleration).max(j / B.jerk);
        match status {
            LimitStatus::Within => prop_assert!(r <= 1.0 + TOL, "ratio {}", r),
            // The reported ratio is a certified upper bound of the sampled one.
            LimitStatus::Exceeded { ratio } => prop_assert!(r <= ratio * (1.0 + TOL)),
        }
    }
}

/// Replans every 0.2 s (5 Hz) to a new random goal from the set point of the moment, with
/// the planner's policy: a replan that reports `Exceeded` is not taken; the current segment
/// goes on and the replan is retried every tick (1 ms here) until it is feasible or the
/// current segment has ended. Checks continuity at each switch and the bounds over the run;
/// returns (replans, retries needed, accepted `Exceeded` plans, worst sampled ratio).
fn replan_run(seed: u64, with_line: bool) -> (usize, usize, usize, f64) {
    let mut rng = seed;
    let mut next = move || {
        // xorshift64*
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut goal = |s: f64| Vector3::new(next() * s, next() * s, next() * s);
    let (mut q, _) = Quintic::plan(
        &Kinematic::default(),
        &goal(1.0),
        &Vector3::zeros(),
        &B,
        0.0,
    );
    let (mut replans, mut retries, mut accepted_exceeded) = (0, 0, 0);
    let dt = 0.001;
    let mut t_seg = 0.0;
    let mut worst = 0.0f64;
    let mut pending: Option<(Vector3<f64>, Vector3<f64>)> = None;
    for tick in 0..10_000 {
        if (tick as u32).is_multiple_of(200) {
            let vf = if with_line {
                goal(0.2)
            } else {
                Vector3::zeros()
            };
            pending = Some((goal(1.0), vf));
            replans += 1;
        }
        if let Some((base, vf)) = pending {
            let now = q.state(t_seg);
            let (nq, status) = Quintic::plan(&now, &base, &vf, &B, 0.0);
            let old_done = t_seg >= q.duration_s();
            if status == LimitStatus::Within || old_done {
                if status != LimitStatus::Within {
                    accepted_exceeded += 1;
                }
                let k = nq.state(0.0);
                assert!((k.position - now.position).norm() < 1e-12);
                assert!((k.velocity - now.velocity).norm() < 1e-12);
                assert!((k.acceleration - now.acceleration).norm() < 1e-12);
                q = nq;
                t_seg = 0.0;
                pending = None;
            } else {
                retries += 1;
            }
        }
        t_seg += dt;
        let k = q.state(t_seg);
        worst = worst
            .max(k.velocity.norm() / B.velocity)
            .max(k.acceleration.norm() / B.acceleration)
            .max(q.jerk(t_seg).norm() / B.jerk);
    }
    (replans, retries, accepted_exceeded, worst)
}

#[test]
fn replanning_from_a_moving_state_is_continuous_and_bounded() {
    let (mut replans, mut retries, mut exceeded) = (0, 0, 0);
    for seed in 1..=20u64 {
        // Rest goals: the current segment always ends at rest, from where any goal is
        // feasible, so the bounds hold everywhere.
        let (n, r, e, worst) = replan_run(seed * 7919, false);
        assert_eq!(e, 0);
        assert!(
            worst <= 1.0 + TOL,
            "seed {seed}: worst sampled ratio {worst}"
        );
        replans += n;
        retries += r;
        // Line goals (the slide's pursuit) with random directions: a segment ending on a
        // line at constant velocity may leave no feasible turn; such plans are counted.
        let (n, r, e, _) = replan_run(seed * 104_729, true);
        replans += n;
        retries += r;
        exceeded += e;
    }
    // Measured with these seeds: 2000 replans, 66962 retry ticks in all (a mean wait of 33 ms:
    // about 15 % of these aggressive replans wait for the current segment), 0 exceeded.
    assert!(
        retries < replans * 50,
        "{retries} retries for {replans} replans"
    );
    assert!(
        exceeded * 20 <= replans,
        "{exceeded} accepted exceeded plans of {replans}"
    );
}

#[test]
fn attitude_from_rest_follows_the_geodesic_at_bounded_rate() {
    let rb = Bounds {
        velocity: 0.8,
        acceleration: 2.0,
        jerk: 10.0,
    };
    for (i, (w0, wg)) in [
        (Vector3::new(0.1, 0.2, 0.3), Vector3::new(-1.0, 0.5, 2.0)),
        (Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 3.0, 0.0)),
        (Vector3::new(1.0, -1.0, 0.5), Vector3::new(1.2, -0.9, 0.4)),
    ]
    .into_iter()
    .enumerate()
    {
        let r0 = exp_so3(&w0);
        let rg = exp_so3(&wg);
        let (seg, status) = AttitudeSegment::plan(&AttitudeState::at_rest(r0), &rg, &rb, 0.0);
        assert_eq!(status, LimitStatus::Within);
        let axis = log_so3(&(r0.transpose() * rg));
        let n = 2000;
        let mut max_rate = 0.0f64;
        for k in 0..=n {
            let t = seg.duration_s() * k as f64 / n as f64;
            let s = seg.state(t);
            max_rate = max_rate.max(s.angular_velocity_w.norm());
            // On the geodesic: log(R0^T R(t)) is parallel to log(R0^T Rg).
            let e = log_so3(&(r0.transpose() * s.rotation));
            assert!(
                e.cross(&axis).norm() < 1e-9 * (1.0 + axis.norm()),
                "case {i} t {t}"
            );
        }
        assert!(
            max_rate <= rb.velocity * (1.0 + TOL),
            "case {i}: {max_rate}"
        );
        let end = seg.state(seg.duration_s());
        assert!(attitude_error_log(&rg, &end.rotation).norm() < 1e-9);
    }
}

#[test]
fn attitude_replanning_keeps_rate_and_acceleration_continuous() {
    let rb = Bounds {
        velocity: 0.8,
        acceleration: 2.0,
        jerk: 10.0,
    };
    let (seg, _) = AttitudeSegment::plan(
        &AttitudeState::at_rest(exp_so3(&Vector3::new(0.3, 0.0, 0.0))),
        &exp_so3(&Vector3::new(0.0, 1.5, 0.5)),
        &rb,
        0.0,
    );
    let t = 0.4 * seg.duration_s();
    let s = seg.state(t);
    assert!(s.angular_velocity_w.norm() > 0.1);
    let (next, _) = AttitudeSegment::plan(&s, &exp_so3(&Vector3::new(-0.5, 0.2, 1.0)), &rb, 0.0);
    let n = next.state(0.0);
    assert!(attitude_error_log(&s.rotation, &n.rotation).norm() < 1e-12);
    assert!((n.angular_velocity_w - s.angular_velocity_w).norm() < 1e-9);
    // The angular acceleration is a central difference on both sides: equal to 1e-6.
    assert!(
        (n.angular_acceleration_w - s.angular_acceleration_w).norm() < 1e-6,
        "{:?} vs {:?}",
        n.angular_acceleration_w,
        s.angular_acceleration_w
    );
}

#[test]
fn attitude_toward_a_turning_goal_joins_it_continuously() {
    let rb = Bounds {
        velocity: 0.8,
        acceleration: 2.0,
        jerk: 10.0,
    };
    let w_g = Vector3::new(0.0, 0.11, 0.0);
    let start = AttitudeState::at_rest(exp_so3(&Vector3::new(0.0, 0.2, 0.0)));
    let goal = exp_so3(&Vector3::new(0.0, 0.25, 0.0));
    let (seg, status) = AttitudeSegment::plan_moving(&start, &goal, &w_g, &rb, 0.0);
    assert_eq!(status, LimitStatus::Within);
    let s0 = seg.state(0.0);
    assert!(attitude_error_log(&start.rotation, &s0.rotation).norm() < 1e-12);
    assert!(s0.angular_velocity_w.norm() < 1e-9);
    assert!(s0.angular_acceleration_w.norm() < 1e-5);
    // After T it follows the goal: R = R_g exp(w_g t), at the rate w_g.
    let t = seg.duration_s() + 0.5;
    let s = seg.state(t);
    assert!(attitude_error_log(&(goal * exp_so3(&(w_g * t))), &s.rotation).norm() < 1e-9);
    assert!((s.rotation.transpose() * s.angular_velocity_w - w_g).norm() < 1e-9);
    // The rate bound holds on the way (|w| <= |w_g| + |phi'|).
    for k in 0..=1000 {
        let s = seg.state(seg.duration_s() * k as f64 / 1000.0);
        assert!(s.angular_velocity_w.norm() <= rb.velocity * (1.0 + TOL));
    }
    // Replanning mid-way keeps the rate continuous.
    let mid = seg.state(0.5 * seg.duration_s());
    let (next, _) = AttitudeSegment::plan_moving(&mid, &goal, &w_g, &rb, 0.0);
    let n = next.state(0.0);
    assert!((n.angular_velocity_w - mid.angular_velocity_w).norm() < 1e-9);
    assert!((n.angular_acceleration_w - mid.angular_acceleration_w).norm() < 1e-5);
}
