//! `realtime` certifies every call and stays within its iteration cap: seeded random
//! wrenches from moderate to far outside the attainable set, without and with the tilt-rate
//! limit, each checked against the cap, the certificate (no `MaxIterations`) and Clarabel's
//! objective on the same problem (never worse by more than 1e-6 relative).

mod common;

use common::{Lcg, random_wrench, vehicle};
use omav_allocation::{
    Allocator, AllocatorSettings, AnyAllocator, Certificate, Phase, Realtime, Status, Strategy,
};
use omav_model::Vehicle;

#[test]
fn every_call_is_certified_within_the_cap() {
    check(&Vehicle::bodie2019(), 3000, 1000);
}

/// The other geometries: rays (no servos), wedges (a narrow tilt range), eight groups (a
/// Newton system larger than the fixed-size kernel).
#[test]
fn other_vehicles_are_certified_within_the_cap() {
    for name in ["hexa_fixed_tilt", "quad_tilt_arms", "octo_tilt_rotor"] {
        check(&vehicle(name), 1000, 200);
    }
}

fn check(v: &Vehicle, calls: usize, min_active: usize) {
    let mut rng = Lcg(0x5eed);
    for dt in [0.0, v.control_period_s()] {
        let settings = AllocatorSettings {
            dt_s: dt,
            ..AllocatorSettings::default()
        };
        let mut rt = Realtime::new(v, &settings).unwrap();
        let mut reference = Strategy::Clarabel
            .available()
            .then(|| Strategy::Clarabel.build(v, &settings).unwrap());
        let cap = rt.iteration_cap();
        let budget = rt.work_budget();
        let mut most_work = 0;
        let mut out = rt.new_output();
        let mut active = 0;
        for k in 0..calls {
            let s = [30.0, 150.0][k % 2];
            let w = random_wrench(v, s, &mut rng);
            let tilts = rt.problem().tilts_rad().to_vec();
            let info = rt.allocate(&w, &mut out);
            // Every fifth call against Clarabel from the same previous tilts.
            if let Some(cl) = reference.as_mut().filter(|_| k % 5 == 0) {
                let f = rt.problem().objective(&out.group_forces_n, &w);
                let f_ref = clarabel_objective(cl, &tilts, &w);
                assert!(
                    (f - f_ref) / f_ref <= 1e-6,
                    "dt {dt} call {k}: {f} vs Clarabel {f_ref} for {w:?} ({info:?})"
                );
            }
            assert!(
                matches!(info.status, Status::Solved | Status::Saturated),
                "dt {dt} call {k}: {info:?}"
            );
            assert!(
                matches!(
                    info.certificate,
                    Certificate::Unconstrained
                        | Certificate::DualGap
                        | Certificate::ObjectiveBound
                        | Certificate::Barrier
                ),
                "dt {dt} call {k}: {info:?}"
            );
            assert!(
                info.iterations <= cap,
                "dt {dt} call {k}: {} > {cap}",
                info.iterations
            );
            assert!(rt.problem().constraint_violation(&out.group_forces_n) <= 1e-9);
            active += usize::from(info.active);
            most_work = most_work.max(rt.work_used());
        }
        // The work budget is a bound, not a limit these calls reach: the hardest keeps a
        // quarter of it in reserve (measured, the most units per vehicle without / with the
        // rate limit: the paper's 327 / 217 of 720, the fixed-tilt hexarotor 61 / 51, the
        // quadrotor 116 / 51 of 720, the eight-group vehicle 327 / 285 of 1020; the paper's
        // 318 / 217 before session 12's forward search of crawls; 318 / 462 and 327 / 472
        // before session 11's wrench dual after a crawl to the cap; with the
        // session-6 weights 303 / 396, 61 / 51, 107 / 51 and 315 / 406).
        assert!(
            4 * most_work <= 3 * budget,
            "dt {dt}: a call used {most_work} of the {budget} work units"
        );
        // The sequence exercises the solver, not only the fast path.
        assert!(active > min_active, "dt {dt}: only {active} active calls");
    }
}

#[test]
fn the_cap_is_the_documented_sum() {
    // 8 wrench-dual steps, 4 n + 8 primal steps, 10 dual steps, 30 interior-point iterations
    // (its loose and tight runs share the cap), a dual polish of 10 and two primal polishes of
    // 4 (of the wrench dual's point, of the dual fallback's).
    let rt = Realtime::new(&Vehicle::bodie2019(), &AllocatorSettings::default()).unwrap();
    assert_eq!(rt.iteration_cap(), 8 + 4 * 6 + 8 + 10 + 30 + 10 + 2 * 4);
    // The phases' caps (what `omav bench` multiplies by each phase's cost) are its parts.
    let phases: u32 = Phase::ALL.iter().map(|&p| rt.phase_cap(p)).sum();
    assert_eq!(phases, rt.iteration_cap());
}

/// The primal method itself certifies nearly every call, with and without the rate limit,
/// on every geometry: the dual and interior-point fallbacks are for rare near-degenerate
/// problems (the interior point's certificate is [`Certificate::Barrier`]; until session 4 it
/// was a log-barrier method's, hence the name).
/// (Each bound failed before its fix: a ray's line counted as an active edge in the
/// certificate's rounding term, so no call of the fixed-tilt vehicle was certified by the
/// primal bound; an anti-cycling pin never cleared and a step blocked a rounding hair from
/// its start sent 14% of rate-limited calls on the paper's vehicle to the barrier; without
/// the second-order correction, near-degenerate calls on the quadrotor crawled into the
/// barrier.)
#[test]
fn the_primal_method_certifies_nearly_every_call() {
    // (vehicle, dt > 0, most fallback certificates allowed, most barrier ones), of 1500 calls.
    // Measured with the start's sweeps and the wrench dual: 0/0, 4/0, 0/0, 0/0, 1/0, 0/0,
    // 2/0, 12/1; with the interior point and the early releases off after a bounce: 0/0, 3/0,
    // 0/0, 0/0, 0/0, 0/0, 4/0, 14/7; with the log barrier before them: 0/0, 2/0, 0/0, 0/0,
    // 0/0, 1/1, 3/0, 15/5; before the three fixes: 0/0, 305/149, 1284/49, 1284/49, 35/26,
    // 10/10, 32/25, 601/456; with the fixes but without the second-order correction of
    // crawling steps: the quadrotor without the rate limit 9/9, the eight-group vehicle 8/1
    // and 39/29. What is left are near-degenerate problems (attainable wrenches whose optimum
    // rests on lambda with some group at a limit) on the eight-group vehicle.
    let cases = [
        ("bodie2019", false, 5, 2),
        ("bodie2019", true, 15, 3),
        ("hexa_fixed_tilt", false, 0, 0),
        ("hexa_fixed_tilt", true, 0, 0),
        ("quad_tilt_arms", true, 5, 2),
        ("quad_tilt_arms", false, 5, 2),
        ("octo_tilt_rotor", false, 10, 3),
        ("octo_tilt_rotor", true, 30, 12),
    ];
    for (name, rate_limited, max_fallback, max_barrier) in cases {
        let v = if name == "bodie2019" {
            Vehicle::bodie2019()
        } else {
            vehicle(name)
        };
        let settings = AllocatorSettings {
            dt_s: if rate_limited {
                v.control_period_s()
            } else {
                0.0
            },
            ..AllocatorSettings::default()
        };
        let mut rt = Realtime::new(&v, &settings).unwrap();
        let mut out = rt.new_output();
        let mut rng = Lcg(0xce27);
        let (mut fallback, mut barrier) = (0, 0);
        for k in 0..1500 {
            let w = random_wrench(&v, [10.0, 40.0, 150.0][k % 3], &mut rng);
            let info = rt.allocate(&w, &mut out);
            match info.certificate {
                Certificate::DualGap | Certificate::Unconstrained => {}
                Certificate::Barrier => {
                    fallback += 1;
                    barrier += 1;
                }
                _ => fallback += 1,
            }
        }
        assert!(
            fallback <= max_fallback && barrier <= max_barrier,
            "{name}, rate limit {rate_limited}: {fallback} fallback certificates ({barrier} \
             barrier) in 1500 calls"
        );
    }
}

/// Calls of the agreement test's distribution (found by `budget_misses` on its default seed)
/// that session 10's code left uncertified at its work budget, one per cause removed since:
/// a tolerance below the objective's own rounding (11974), a primal run crawling to its cap
/// that skipped the wrench dual (291707), the wrench dual's better point dropped for want of
/// a KKT bound (541496, 796590), the primal method stopping where its bound (M2) could not
/// certify (1480658). Each is now certified, at least as good as Clarabel's point to 1e-6,
/// and KKT-tight.
#[test]
fn the_calls_session_10_left_uncertified_are_certified() {
    let calls: [Call; 5] = [
        // call 11974
        (
            [
                35.14450447995243,
                -26.40822673828538,
                70.76391910155438,
                -5.086941214692889,
                7.010461513804976,
                4.294946329277243,
            ],
            [
                -0.5457667887373558,
                -1.129820837642541,
                -1.4234666838297125,
                0.27370906560646,
                0.5014702047056816,
                0.1101046900654401,
            ],
            0.0,
        ),
        // call 291707
        (
            [
                -9.61502191303628,
                7.080624103182673,
                41.67417664717204,
                2.406595794015901,
                1.6760332043735302,
                2.552978610219315,
            ],
            [
                0.5865482870333469,
                1.7234795190753713,
                -0.9814468210593454,
                0.6617375970701849,
                1.2457956181904404,
                -1.5593675480576974,
            ],
            0.05,
        ),
        // call 541496
        (
            [
                2.9038654539886375,
                -2.3981758651074117,
                51.290303241493056,
                0.4525816244006869,
                -0.34388155869094916,
                -0.2146796152303474,
            ],
            [
                2.374616351785833,
                -0.27069624439077966,
                0.12783022169882807,
                -2.3344534976937927,
                0.9678906366848476,
                -0.5439711799827078,
            ],
            0.05,
        ),
        // call 796590
        (
            [
                4.295218696778969,
                -0.8447148495552992,
                49.781475317032566,
                -0.26163842405542304,
                0.30524785690222056,
                -0.4079119688908766,
            ],
            [
                0.25873214172439596,
                -1.4955030548411739,
                1.6684763063152168,
                0.009036358886367779,
                -1.2742583281001887,
                0.2069237993388251,
            ],
            0.05,
        ),
        // call 1480658
        (
            [
                -46.172852842042,
                55.04962079278914,
                -8.288331169181099,
                3.839196746026015,
                -4.107471534228151,
                -7.963958648692393,
            ],
            [
                -1.6875729869992964,
                1.919235241922875,
                0.5459951468609363,
                2.2265608966120363,
                -0.24567832774226384,
                0.8620385036222009,
            ],
            0.05,
        ),
    ];
    assert_certified(&calls);
}

/// Calls of the same distribution (`budget_misses` on the seed named) that session 11's code
/// left uncertified: crawls of the primal method near the attainable set, finished by the
/// forward search of a crawl (49567, 461359) or by the primal steps from the wrench dual's
/// worse point (313134); and one session 11's code certified that the forward search alone
/// loses (1271187: it moved the primal point to where the wrench dual, started from it, fell
/// short of its quadratic region in its 8 steps; the primal steps from the dual's point then
/// certify it). Each is certified, at least as good as Clarabel's point to 1e-6, and KKT-tight.
#[test]
fn the_calls_session_11_left_uncertified_are_certified() {
    let calls: [Call; 4] = [
        // call 49567 of seed 11590119
        (
            [
                -2.165693315748558,
                -2.5592635574616796,
                50.08012723244929,
                -0.08141465350217059,
                0.2592538644511886,
                0.15085541185150686,
            ],
            [
                -0.34859628132280873,
                1.7863662419875457,
                -1.183405845540775,
                0.5350982227119179,
                -0.18711396761533639,
                -2.01469737860791,
            ],
            0.05,
        ),
        // call 461359 of seed 11590119
        (
            [
                -4.7506918490731085,
                1.2627260861416412,
                48.12958852911632,
                -0.08728180409713626,
                -0.1731099201075752,
                -0.4882531684545136,
            ],
            [
                -1.194836656404704,
                1.8356541899002439,
                -0.1871051666518202,
                2.408712758182194,
                0.09058225994681379,
                0.6857415163612739,
            ],
            0.05,
        ),
        // call 313134 of seed 404
        (
            [
                -4.890406666902524,
                3.62881462790312,
                49.103262910299314,
                0.28621159228022364,
                -0.09945817761731714,
                0.41043932595165067,
            ],
            [
                2.770888628373031,
                -0.47291624706980695,
                -1.0366151653665656,
                1.2235034931224202,
                -1.0509187527943056,
                0.980833119341245,
            ],
            0.05,
        ),
        // call 1271187 of seed 7
        (
            [
                4.9233038113614676,
                -4.358929023380571,
                42.52142236430653,
                -0.05382033020872323,
                -0.14265942830456724,
                -0.19551619725309013,
            ],
            [
                -2.6274741584567245,
                -0.26547643468268234,
                1.3252908355080244,
                -2.2284319273348494,
                -0.3392081941761669,
                0.8716516182849325,
            ],
            0.05,
        ),
    ];
    assert_certified(&calls);
}

/// Calls of the same distribution that session 12's code left uncertified, more than 1e-6
/// above Clarabel (`budget_misses` on the seeds named): the wrench dual after a primal crawl
/// stopped at a line search whose eight halvings found no decrease (`Phi` curved along the
/// step where its semi-smooth Hessian saw none; the parabola's minimizer after the halvings
/// continues it: the first four); and the wrench dual ran first, stopped after one step, and
/// the crawl that followed skipped it (858151; it now runs again from the crawl's point with
/// the steps left). Each is certified, at least as good as Clarabel's point to 1e-6, and
/// KKT-tight.
#[test]
fn the_calls_session_12_left_uncertified_are_certified() {
    let calls: [Call; 5] = [
        // call 852088 of seed 7
        (
            [
                63.32873180998418,
                -21.983095239733142,
                16.091268284672317,
                7.533108696733466,
                1.52344503646213,
                8.484357291874792,
            ],
            [
                1.3113829919510565,
                -0.28899765177168035,
                2.541060110609588,
                -2.271190912339624,
                -2.956951811653977,
                -2.1137560361242533,
            ],
            0.0,
        ),
        // call 1344974 of seed 5
        (
            [
                -1.1948362399323964,
                0.022633581646616108,
                42.065416065399305,
                0.06432364301753368,
                -0.11879320955642969,
                -0.380380070579992,
            ],
            [
                -0.4206088978662992,
                1.2551050382507354,
                1.879731407644095,
                0.013563447575145382,
                2.085010447989065,
                1.5244724385483854,
            ],
            0.05,
        ),
        // call 449541 of seed 6
        (
            [
                4.049243373413125,
                52.52692421562244,
                2.3940223533391887,
                0.07194498302993235,
                5.874681886209543,
                -0.3730026854215085,
            ],
            [
                -2.300439240449391,
                0.6056106484767687,
                2.448101539565948,
                1.1657969895992588,
                -0.10969354156361089,
                -1.697948723067929,
            ],
            0.05,
        ),
        // call 381166 of seed 606
        (
            [
                -2.958119202340088,
                -4.940127599577663,
                42.307816009808306,
                0.14094858764735863,
                0.4734638157300206,
                0.43606989166792653,
            ],
            [
                -0.4212551526503434,
                0.6983941813802925,
                -2.516701686481478,
                -0.595363761599681,
                1.7171170947486614,
                -0.7409903092274952,
            ],
            0.05,
        ),
        // call 858151 of seed 5
        (
            [
                -26.5067233347813,
                -0.767409482093282,
                36.23641590613033,
                -1.092842583255576,
                2.635047744536656,
                -1.1500539781692058,
            ],
            [
                -1.276493338275893,
                1.2691670947949154,
                0.24616409291559638,
                -1.3709636039109343,
                1.4313333556367276,
                0.8211848869056135,
            ],
            0.05,
        ),
    ];
    assert_certified(&calls);
}

/// A wrench, the previous tilts (rad) and `dt` (s): one call of `budget_misses`.
type Call = ([f64; 6], [f64; 6], f64);

/// Each call is certified within the work budget, KKT-tight (1e-6) and, where Clarabel is
/// built, at least as good as its point to 1e-6 relative.
fn assert_certified(calls: &[Call]) {
    let v = Vehicle::bodie2019();
    for (k, (w, tilts, dt)) in calls.iter().enumerate() {
        let settings = AllocatorSettings {
            dt_s: *dt,
            ..AllocatorSettings::default()
        };
        let mut rt = Realtime::new(&v, &settings).unwrap();
        rt.reset(tilts).unwrap();
        let mut out = rt.new_output();
        let info = rt.allocate(w, &mut out);
        assert!(
            matches!(info.status, Status::Solved | Status::Saturated)
                && info.certificate != Certificate::None,
            "call {k}: {info:?}"
        );
        assert!(rt.work_used() <= rt.work_budget(), "call {k}");
        let kkt = rt.problem().kkt_residual(&out.group_forces_n, w);
        assert!(kkt <= 1e-6, "call {k}: KKT residual {kkt}");
        if Strategy::Clarabel.available() {
            let mut cl = Strategy::Clarabel.build(&v, &settings).unwrap();
            let f = rt.problem().objective(&out.group_forces_n, w);
            let f_ref = clarabel_objective(&mut cl, tilts, w);
            assert!(
                (f - f_ref) / f_ref <= 1e-6,
                "call {k}: {f} vs Clarabel {f_ref}"
            );
        }
    }
}

/// Clarabel's objective (R1) on `w` from the previous tilts `tilts` (the ground truth the
/// tests compare `realtime`'s objective with).
fn clarabel_objective(cl: &mut AnyAllocator, tilts: &[f64], w: &[f64; 6]) -> f64 {
    cl.reset(tilts).unwrap();
    let mut o = cl.new_output();
    cl.allocate(w, &mut o);
    cl.problem().objective(&o.group_forces_n, w)
}
