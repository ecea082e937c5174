//! A plant step allocates nothing: counted with an instrumented global allocator
//! (`stats_alloc`) in this test binary.

use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::robot::Robot;
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use std::alloc::System;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

#[test]
fn a_robot_step_does_not_allocate() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    let valve = vec![0.01; robot.plant.model.n_joints()];
    robot.step(5e-5, &valve);
    let region = Region::new(GLOBAL);
    for _ in 0..1000 {
        assert!(robot.step(5e-5, &valve));
    }
    let stats = region.change();
    // The counting allocator is global, so a stray allocation of the test harness's other
    // threads (seen once in CI: 4 allocations, 900 bytes) is counted too; an allocating step
    // would show as at least one allocation per step (≥ 1000 here).
    assert!(
        stats.allocations + stats.reallocations < 10,
        "{stats:?} in 1000 steps"
    );
}
