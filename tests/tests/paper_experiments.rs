//! The paper's experiments (Table III) reproduced in simulation: every built-in scenario runs
//! its full duration through the whole stack (impedance controller, momentum estimator,
//! allocation, actuator lags, contact with friction, sensor noise) and every assertion drawn
//! from the paper's text holds, as do the comparisons between experiments (rope pull 2 moves
//! more than rope pull 1, rope pull 4 yields in yaw more than rope pull 5).

use std::path::Path;

use omav_sim::builtin::{BUILTIN, COMPARISONS, builtin};
use omav_sim::runner::{RunOptions, run};

#[test]
fn every_builtin_experiment_passes_its_assertions() {
    let mut metrics = Vec::new();
    for (name, _) in BUILTIN {
        let s = builtin(name).unwrap();
        let r = run(&s, Path::new("."), &RunOptions::default()).unwrap();
        let failed: Vec<String> = r
            .assertions
            .iter()
            .filter(|a| !a.passed)
            .map(|a| format!("{} (value {})", a.name, a.value))
            .collect();
        assert!(failed.is_empty(), "{name}: failed {failed:?}");
        metrics.push((name.to_string(), r.metrics));
    }
    for (desc, a, ma, b, mb) in COMPARISONS {
        let get = |s: &str, k: &str| {
            metrics
                .iter()
                .find(|(n, _)| n == s)
                .and_then(|(_, m)| m.get(k))
                .and_then(serde_json::Value::as_f64)
                .unwrap()
        };
        assert!(
            get(a, ma) > get(b, mb),
            "{desc}: {} vs {}",
            get(a, ma),
            get(b, mb)
        );
    }
}

/// The closed loop works with every allocation strategy built into this binary: a contact
/// task (push-and-slide, shortened) stays stable and within the thrust and tilt-rate limits.
#[test]
fn closed_loop_runs_with_every_strategy() {
    let s = builtin("push-and-slide").unwrap();
    for strategy in omav_allocation::Strategy::ALL {
        if !strategy.available() {
            continue;
        }
        let opts = RunOptions {
            strategy: Some(strategy.name().into()),
            duration_s: Some(12.0),
        };
        let r = run(&s, Path::new("."), &opts).unwrap();
        let m = &r.metrics;
        assert_eq!(m["non_finite"], false, "{}", strategy.name());
        let thrust = m["max_group_thrust_n"].as_f64().unwrap();
        assert!(thrust <= m["thrust_limit_n"].as_f64().unwrap() * (1.0 + 1e-9));
        let rate = m["max_tilt_rate_rad_s"].as_f64().unwrap();
        assert!(rate <= m["tilt_rate_limit_rad_s"].as_f64().unwrap() * (1.0 + 1e-9));
        let err = m["max_attitude_error_rad"].as_f64().unwrap();
        assert!(err < 0.1, "{}: attitude error {err}", strategy.name());
        assert!(
            m["contact_time_s"].as_f64().unwrap() > 3.0,
            "{} reached the wall",
            strategy.name()
        );
    }
}
