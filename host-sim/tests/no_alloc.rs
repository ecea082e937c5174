//! A plant step allocates nothing, on either kernel: counted with an instrumented global allocator
//! (`stats_alloc`) in this test binary.

use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::robot::Robot;
use host_sim::sim::Kernel;
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use std::alloc::System;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// One test for both kernels: the counter is global, so a second test's set-up on another
/// thread would be counted in this one's region.
#[test]
fn a_robot_step_does_not_allocate() {
    steps_without_allocating(Kernel::Reference);
    steps_without_allocating(Kernel::Fast);
}

fn steps_without_allocating(kernel: Kernel) {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    robot.plant.kernel = kernel;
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
        "{kernel:?}: {stats:?} in 1000 steps"
    );
}
