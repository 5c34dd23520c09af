//! Allocation strategies head to head through the `Allocator` trait on the same seeded
//! wrench sequences: hover (fast path), smooth trajectory with the tilt-rate limit, aggressive
//! random and saturated wrenches (exact path). Compare strategies as ratios within one run.

use criterion::{Criterion, criterion_group, criterion_main};
use omav_allocation::{Allocator, AllocatorSettings, Strategy};
use omav_model::Vehicle;
use std::hint::black_box;

fn rng(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn sequence(v: &Vehicle, kind: &str, len: usize) -> Vec<[f64; 6]> {
    let mg = v.weight_n();
    let mut seed = 42;
    (0..len)
        .map(|k| {
            let t = k as f64 * v.control_period_s();
            match kind {
                "hover" => [0.0, 0.0, mg, 0.0, 0.0, 0.0],
                "smooth" => [
                    4.0 * (0.5 * t).sin() + if (t % 20.0) > 12.0 { 15.0 } else { 0.0 },
                    3.0 * (0.31 * t).cos(),
                    mg + 3.0 * (0.7 * t).sin(),
                    0.4 * (1.1 * t).sin(),
                    0.3 * (0.9 * t).cos(),
                    0.2 * (0.4 * t).sin(),
                ],
                "aggressive" => {
                    let mut r = || rng(&mut seed);
                    [
                        30.0 * r(),
                        30.0 * r(),
                        mg + 30.0 * r(),
                        3.0 * r(),
                        3.0 * r(),
                        3.0 * r(),
                    ]
                }
                _ => {
                    let mut r = || rng(&mut seed);
                    [
                        150.0 * r(),
                        150.0 * r(),
                        mg + 150.0 * r(),
                        15.0 * r(),
                        15.0 * r(),
                        15.0 * r(),
                    ]
                }
            }
        })
        .collect()
}

fn allocation(c: &mut Criterion) {
    let v = Vehicle::bodie2019();
    for kind in ["hover", "smooth", "aggressive", "saturated"] {
        let dt = if kind == "smooth" {
            v.control_period_s()
        } else {
            0.0
        };
        let settings = AllocatorSettings {
            dt_s: dt,
            ..AllocatorSettings::default()
        };
        let seq = sequence(&v, kind, 4096);
        let mut group = c.benchmark_group(format!("allocation/{kind}"));
        for s in Strategy::ALL {
            if !s.available() {
                continue;
            }
            let mut a = s.build(&v, &settings).expect("strategy builds");
            let mut out = a.new_output();
            let mut k = 0;
            group.bench_function(s.name(), |b| {
                b.iter(|| {
                    k = (k + 1) % seq.len();
                    black_box(a.allocate(black_box(&seq[k]), &mut out))
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, allocation);
criterion_main!(benches);
