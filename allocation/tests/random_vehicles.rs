//! Random vehicles: the allocator must take any vehicle a config file describes, so this test
//! builds valid vehicles of 1 to 10 groups at random (arm positions, tilt axes horizontal or
//! not, thrust axes, servo ranges of a full turn, none, a hair, or up to 6 rad wide and
//! off-centre, one or two rotors with or without an idle speed, rate limits, wrench weights
//! over six decades, regularization down to 1e-9), and runs wrenches from zero and hover to
//! 1e150, with groups failing and coming back at run time, through `pinv`, `realtime` and,
//! without the rate limit, Clarabel. Every call of every strategy must give a status other
//! than `InvalidInput`, finite outputs, no group outside its set by more than 1e-6 N and every
//! rotor at zero or within its speed limits.
//!
//! It also reports how often `realtime` returns `MaxIterations` and how far its objective
//! ends above Clarabel's: not asserted at the default work budget, which bounds every call's
//! time and was sized on the paper's vehicle, while these vehicles are far harder (the README
//! gives the figures). A second test asserts that those misses are the budget's: with
//! `CERTIFYING_BUDGET` units every call below the extreme wrenches certifies and none ends
//! above Clarabel. 160 vehicles by default (a few seconds; vehicle 144 is one the projection
//! fault put outside its set); `OMAV_RANDOM_VEHICLES=1000 cargo test --release -p
//! omav-allocation --test random_vehicles -- --nocapture` runs more, and `OMAV_WORK_BUDGET=N`
//! runs the first test at `N` units.
//!
//! It found the projection onto a half-turn wedge (a servo range wider than a half turn)
//! sending a point on its edge line to zero force when rounding failed both its tests
//! (`GroupSet::project`): on 400 such vehicles (an earlier form of this generator) `pinv` and
//! `realtime` then read up to 6 N outside their sets and `realtime` ended up to 1e8 times
//! above Clarabel.

mod common;

use common::Lcg;
use omav_allocation::{
    AllocationOutput, Allocator, AllocatorSettings, Certificate, Pinv, Realtime, Status, Strategy,
};
use omav_model::Vehicle;

/// Uniform in `[0, 1)`.
fn unit(rng: &mut Lcg) -> f64 {
    0.5 * (rng.sym() + 1.0)
}

/// A random unit vector.
fn direction(rng: &mut Lcg) -> [f64; 3] {
    loop {
        let v = [rng.sym(), rng.sym(), rng.sym()];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if n > 0.1 {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A random vehicle from the paper's (its rotors' coefficients, mass and the rest), or
/// `None` when the model rejects it.
fn random_vehicle(rng: &mut Lcg) -> Option<Vehicle> {
    use core::f64::consts::{PI, TAU};
    let mut v = Vehicle::bodie2019();
    let proto = v.arms[0].clone();
    v.arms.clear();
    let n = 1 + (unit(rng) * 10.0) as usize;
    for i in 0..n {
        let mut a = proto.clone();
        let ang = i as f64 / n as f64 * TAU + 0.3 * rng.sym();
        let rad = 0.1 + 0.4 * unit(rng);
        a.position_m = [rad * ang.cos(), rad * ang.sin(), 0.05 * rng.sym()];
        let radial = unit(rng) < 0.5;
        a.tilt_axis = if radial {
            [ang.cos(), ang.sin(), 0.0]
        } else {
            direction(rng)
        };
        let t = cross(a.tilt_axis, direction(rng));
        let tn = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        a.thrust_axis_at_zero_tilt = if radial && unit(rng) < 0.5 {
            [0.0, 0.0, 1.0]
        } else {
            [t[0] / tn, t[1] / tn, t[2] / tn]
        };
        let k = unit(rng);
        (a.tilt_min_rad, a.tilt_max_rad) = if k < 0.3 {
            (-PI, PI)
        } else if k < 0.4 {
            (0.0, 0.0)
        } else if k < 0.5 {
            (-0.01, 0.02)
        } else {
            let (c, w) = (0.5 * rng.sym(), 3.0 * unit(rng));
            (c - w, c + w)
        };
        a.tilt_rate_max_rad_s = 0.5 + 10.0 * unit(rng);
        if unit(rng) < 0.3 {
            a.rotors.truncate(1);
        }
        for r in &mut a.rotors {
            if unit(rng) < 0.2 {
                r.speed_min_rad_s = 0.0;
            }
            r.speed_max_rad_s = r.speed_min_rad_s + 100.0 + 1500.0 * unit(rng);
        }
        v.arms.push(a);
    }
    if unit(rng) < 0.3 {
        for w in &mut v.allocation.wrench_weights {
            *w = 10f64.powf(3.0 * rng.sym());
        }
    }
    if unit(rng) < 0.2 {
        v.allocation.regularization = 10f64.powf(-9.0 + 6.0 * unit(rng));
    }
    v.validate().ok().map(|()| v)
}

/// Every rotor at zero or within its speed limits.
fn speeds_ok(v: &Vehicle, speeds: &[f64]) -> bool {
    let limits = v.arms.iter().flat_map(|a| &a.rotors);
    speeds.len() == limits.clone().count()
        && speeds
            .iter()
            .zip(limits)
            .all(|(&s, r)| s == 0.0 || (s >= r.speed_min_rad_s && s <= r.speed_max_rad_s))
}

/// One call's checks: a status other than `InvalidInput`, finite outputs, every group in its
/// set to 1e-6 N, every rotor at zero or within its limits.
fn check(
    v: &Vehicle,
    (name, (seed, dt, k)): (&str, (u64, f64, usize)),
    a: &dyn Allocator,
    status: Status,
    o: &AllocationOutput,
) {
    assert_ne!(
        status,
        Status::InvalidInput,
        "{name} seed {seed} dt {dt} k {k}"
    );
    let finite = o
        .rotor_speeds_rad_s
        .iter()
        .chain(&o.tilt_angles_rad)
        .chain(&o.group_forces_n)
        .all(|x| x.is_finite());
    assert!(finite, "{name} seed {seed} dt {dt} k {k}: {o:?}");
    let viol = a.problem().constraint_violation(&o.group_forces_n);
    assert!(
        viol <= 1e-6,
        "{name} seed {seed} dt {dt} k {k}: {viol} N outside"
    );
    assert!(
        speeds_ok(v, &o.rotor_speeds_rad_s),
        "{name} seed {seed} dt {dt} k {k}: {:?}",
        o.rotor_speeds_rad_s
    );
}

/// What one pass over the random vehicles counted.
#[derive(Debug, Default)]
struct Tally {
    /// Allocator settings built (vehicle and `dt`).
    built: u64,
    calls: u64,
    /// `realtime` calls that returned `MaxIterations`: all, and those at wrenches of 1e150.
    uncertified: u64,
    uncertified_extreme: u64,
    /// Calls compared with Clarabel, those more than 1e-6 above it, the largest signed gap.
    compared: u64,
    above: u64,
    worst_gap: f64,
    /// The most Clarabel's objective ends above a call `realtime` certified, relative to
    /// Clarabel's.
    reference_excess: f64,
}

/// The test's vehicle count: `OMAV_RANDOM_VEHICLES`, 160 by default.
fn vehicle_count() -> u64 {
    std::env::var("OMAV_RANDOM_VEHICLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(160)
}

/// Runs `count` random vehicles (three `dt` each, 300 calls a setting) through `pinv`,
/// `realtime` at `work_budget` and, where it runs, Clarabel, checking every call (`check`).
fn run(count: u64, work_budget: u32) -> Tally {
    let mut t = Tally {
        worst_gap: f64::NEG_INFINITY,
        ..Tally::default()
    };
    for seed in 0..count {
        let mut rng = Lcg(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x0a11_0ca7e);
        let Some(v) = random_vehicle(&mut rng) else {
            continue;
        };
        for dt in [0.0, v.control_period_s(), 0.1] {
            let settings = AllocatorSettings {
                dt_s: dt,
                work_budget,
                ..AllocatorSettings::default()
            };
            // A vehicle whose allocation matrix lacks rank is refused by every strategy.
            let Ok(mut rt) = Realtime::new(&v, &settings) else {
                assert!(Pinv::new(&v, &settings).is_err(), "seed {seed}");
                continue;
            };
            let mut pinv = Pinv::new(&v, &settings).unwrap();
            // The reference where this build has it (feature `clarabel`, on by default).
            let mut clarabel = (dt == 0.0 && Strategy::Clarabel.available())
                .then(|| Strategy::Clarabel.build(&v, &settings).unwrap());
            t.built += 1;
            let (mut o_rt, mut o_pinv, mut o_cl) =
                (rt.new_output(), pinv.new_output(), rt.new_output());
            for k in 0..300 {
                let scale = [0.0, 1e-9, 1.0, 10.0, 50.0, 300.0, 1e6, 1e150][k % 8];
                let mut w = [0.0; 6];
                for x in &mut w {
                    *x = scale * rng.sym();
                }
                if k % 8 == 0 {
                    w[2] = v.weight_n();
                }
                if k % 50 == 7 {
                    let g = (unit(&mut rng) * v.arms.len() as f64) as usize;
                    let failed = unit(&mut rng) < 0.7;
                    // Refused (the rest could not make every wrench direction) or taken
                    // by every strategy alike.
                    if rt.set_group_failed(g, failed).is_ok() {
                        pinv.set_group_failed(g, failed).unwrap();
                        if let Some(c) = clarabel.as_mut() {
                            c.set_group_failed(g, failed).unwrap();
                        }
                    }
                }
                t.calls += 1;
                let at = (seed, dt, k);
                let i_rt = rt.allocate(&w, &mut o_rt);
                check(&v, ("realtime", at), &rt, i_rt.status, &o_rt);
                let i_pinv = pinv.allocate(&w, &mut o_pinv);
                check(&v, ("pinv", at), &pinv, i_pinv.status, &o_pinv);
                if i_rt.status == Status::MaxIterations {
                    t.uncertified += 1;
                    t.uncertified_extreme += u64::from(scale > 1e100);
                }
                if let Some(c) = clarabel.as_mut()
                    && k % 2 == 0
                    && scale < 1e5
                {
                    let i_cl = c.allocate(&w, &mut o_cl);
                    check(&v, ("clarabel", at), c, i_cl.status, &o_cl);
                    if i_cl.status != Status::Numerical && i_cl.status != Status::MaxIterations {
                        let f_rt = rt.problem().objective(&o_rt.group_forces_n, &w);
                        let f_cl = c.problem().objective(&o_cl.group_forces_n, &w);
                        let gap = (f_rt - f_cl) / f_cl.abs().max(1e-300);
                        t.worst_gap = t.worst_gap.max(gap);
                        if i_rt.status != Status::MaxIterations {
                            t.reference_excess = t.reference_excess.max(-gap);
                        }
                        t.compared += 1;
                        t.above += u64::from(gap > 1e-6 && f_rt - f_cl > 1e-12);
                    }
                }
            }
        }
    }
    t
}

#[test]
#[allow(clippy::print_stderr)] // reports the optimality figures it does not assert
fn every_strategy_stays_feasible_on_random_vehicles() {
    let count = vehicle_count();
    // `realtime`'s work budget (0, the default: the allocator's own for the group count).
    let work_budget: u32 = std::env::var("OMAV_WORK_BUDGET")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let t = run(count, work_budget);
    // The generator makes mostly valid vehicles (the test is not idle).
    assert!(
        t.built >= 2 * count,
        "{} allocator sets of {count} vehicles",
        t.built
    );
    eprintln!(
        "work budget {work_budget} (0: the default), {} vehicle settings, {} calls: realtime \
         MaxIterations {} ({} at wrenches of 1e150); of {} compared with Clarabel, more than \
         1e-6 above it {}, worst signed gap {:e}; Clarabel at most {:e} above a certified \
         call",
        t.built,
        t.calls,
        t.uncertified,
        t.uncertified_extreme,
        t.compared,
        t.above,
        t.worst_gap,
        t.reference_excess
    );
}

/// The misses at the default budget are the budget's: with `CERTIFYING_BUDGET` units a call,
/// every call below the extreme wrenches certifies, so none ends above Clarabel. At wrenches
/// of 1e150, `F` is about 1e300 and its rounding (1e-16 of it) hides every decrease the
/// wrench error can make (about `|w| f_max`), so no budget certifies those; they stay
/// feasible and finite (`check`).
#[test]
fn with_a_larger_budget_every_call_below_the_extreme_wrenches_certifies() {
    let count = vehicle_count();
    let t = run(count, CERTIFYING_BUDGET);
    assert!(t.built >= 2 * count && t.compared > 0, "{t:?}");
    assert_eq!(t.uncertified, t.uncertified_extreme, "{t:?}");
    assert_eq!(t.above, 0, "{t:?}");
}

/// A work budget that certifies every call of 1,000 random vehicles below the extreme
/// wrenches (measured: 1,500 units left 4 uncertified, 3,000 none; the default, `max(720,
/// 150 n - 180)`, 262, and 37 of the calls compared with Clarabel ended more than 1e-6 above
/// it; with no limit, no call below those wrenches used more than 1,711 units).
const CERTIFYING_BUDGET: u32 = 3000;

/// Clarabel, the reference, must not stop at its reduced tolerances: on random vehicle 783's
/// hover its first solve ends `AlmostSolved` 29% above the optimum `realtime` certifies
/// (8.05e-4 against 6.24e-4; Clarabel's tolerances are relative to its shifted objective,
/// about -3.4e3 here), and the retry without equilibration solves it to 1.5e-5 of it.
#[test]
fn clarabel_retries_a_stop_at_reduced_accuracy() {
    if !Strategy::Clarabel.available() {
        return;
    }
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/vehicles/random_783.toml"
    );
    let v = Vehicle::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let settings = AllocatorSettings::default();
    let mut rt = Realtime::new(&v, &settings).unwrap();
    let mut clarabel = Strategy::Clarabel.build(&v, &settings).unwrap();
    let (mut o_rt, mut o_cl) = (rt.new_output(), clarabel.new_output());
    let mut w = [0.0; 6];
    w[2] = v.weight_n();
    let i_rt = rt.allocate(&w, &mut o_rt);
    assert_eq!(i_rt.certificate, Certificate::DualGap, "{i_rt:?}");
    let i_cl = clarabel.allocate(&w, &mut o_cl);
    assert_ne!(i_cl.status, Status::MaxIterations, "{i_cl:?}");
    let f_rt = rt.problem().objective(&o_rt.group_forces_n, &w);
    let f_cl = clarabel.problem().objective(&o_cl.group_forces_n, &w);
    assert!(
        (f_cl - f_rt).abs() <= 1e-4 * f_rt,
        "Clarabel {f_cl:e} ({i_cl:?}), realtime (certified) {f_rt:e}"
    );
}
