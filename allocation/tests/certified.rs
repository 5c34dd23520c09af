//! `realtime` certifies every call and stays within its iteration cap: seeded random
//! wrenches from moderate to far outside the attainable set, without and with the tilt-rate
//! limit, each checked against the cap and the certificate (no `MaxIterations`).

mod common;

use common::{Lcg, random_wrench};
use omav_allocation::{Allocator, AllocatorSettings, Certificate, Realtime, Status};
use omav_model::Vehicle;

#[test]
fn every_call_is_certified_within_the_cap() {
    let v = Vehicle::bodie2019();
    let mut rng = Lcg(0x5eed);
    for dt in [0.0, v.control_period_s()] {
        let settings = AllocatorSettings {
            dt_s: dt,
            ..AllocatorSettings::default()
        };
        let mut rt = Realtime::new(&v, &settings).unwrap();
        let cap = rt.iteration_cap();
        let mut out = rt.new_output();
        let mut active = 0;
        for k in 0..3000 {
            let s = [30.0, 150.0][k % 2];
            let w = random_wrench(&v, s, &mut rng);
            let info = rt.allocate(&w, &mut out);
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
        }
        // The sequence exercises the solver, not only the fast path.
        assert!(active > 1000, "dt {dt}: only {active} active calls");
    }
    // The cap is the documented sum for the default settings: 4 n + 8 primal steps, 10 dual
    // steps, two barrier runs of 60, a dual polish of 10 and a primal polish of 4.
    let rt = Realtime::new(&v, &AllocatorSettings::default()).unwrap();
    assert_eq!(rt.iteration_cap(), 4 * 6 + 8 + 10 + 2 * 60 + 10 + 4);
}
