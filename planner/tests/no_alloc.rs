//! The per-tick update allocates nothing: a counting global allocator sees zero allocations
//! over a whole mission (approach, align, contact, slide, leave, hold; a coverage run; the
//! aborts), once the planner is built.
//!
//! The counting allocator (`omav-test-support`) counts the measuring thread only.

mod common;

use common::{Sim, wall};
use nalgebra::Vector3;
use omav_planner::{
    Command, CoverageConfig, CoverageMode, CoveragePlan, Phase, PlannerConfig, VehicleState,
};
use omav_test_support::{CountingAllocator, count_allocations as counted};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn updates_do_not_allocate() {
    let start = VehicleState::level_at(Vector3::new(0.0, 0.0, 1.0));
    let mut sim = Sim::new(PlannerConfig::default(), wall(), start);
    let mut phases = 0;
    let n = counted(|| {
        sim.planner.command(Command::Approach {
            tool_goal_w_m: Vector3::new(1.1, 0.0, 1.0),
        });
        let mut last = Phase::Hold;
        for _ in 0..5000 {
            let sp = sim.step();
            if sp.phase != last {
                phases += 1;
                last = sp.phase;
            }
        }
        // Aborts: force in approach, then a tracking error.
        sim.planner.command(Command::Approach {
            tool_goal_w_m: Vector3::new(1.1, 0.0, 1.0),
        });
        sim.force_w_n = Vector3::new(100.0, 0.0, 0.0);
        for _ in 0..100 {
            sim.step();
        }
        sim.force_w_n = Vector3::zeros();
        sim.state_offset_m = Vector3::new(1.0, 0.0, 0.0);
        sim.step();
        sim.state_offset_m = Vector3::zeros();
    });
    assert_eq!(phases, 6, "the mission did not run through");
    assert_eq!(n, 0, "{n} allocations in the per-tick path");

    // A coverage run: the plan is built (allocating) before, the run does not allocate.
    let seed = *sim.planner.surface().unwrap();
    let plan = CoveragePlan::new(
        &seed,
        &Vector3::y(),
        &CoverageConfig {
            mode: CoverageMode::SlideRows,
            ..CoverageConfig::default()
        },
        &PlannerConfig::default().target,
    )
    .unwrap();
    let mut sim = Sim::new(PlannerConfig::default(), wall(), start);
    sim.planner.command(Command::Approach {
        tool_goal_w_m: Vector3::new(1.1, 0.0, 1.0),
    });
    sim.run_until(20.0, |sp| sp.phase == Phase::Contact);
    sim.planner.command(Command::Leave);
    sim.run_until(20.0, |sp| sp.phase == Phase::Hold);
    sim.planner.start_coverage(plan);
    let mut visited = 0;
    let n = counted(|| {
        for _ in 0..20_000 {
            let sp = sim.step();
            if let Some(i) = sp.coverage_index {
                visited = visited.max(i + 1);
            }
        }
    });
    assert_eq!(visited, 3);
    assert_eq!(n, 0, "{n} allocations in a coverage run");
}
