//! The PR-MPC planners (one and two footsteps, f64 and f32) on arbitrary requests: NaN, ±inf,
//! huge values, feet in any place. A plan is either refused with an error or comes back with
//! every number in it finite.
#![no_main]

use firmware::mpc::planner::{
    AxisState, LipmState, Plan, PlanRequest, StepMode, StepPlanner, StepPlanner2, StepRegion,
};
use firmware::num::Real;
use fuzz::Bytes;
use hal::Side;
use libfuzzer_sys::fuzz_target;

fn request(b: &mut Bytes<'_>) -> PlanRequest<f64> {
    let axis = |b: &mut Bytes<'_>| AxisState {
        com_m: b.value(0.5),
        com_vel_mps: b.value(3.0),
        cop_m: b.value(0.5),
        force_n: b.value(300.0),
    };
    let x = axis(b);
    let y = axis(b);
    PlanRequest {
        state: LipmState { x, y },
        left_foot_m: [b.value(0.5), b.value(0.5)],
        right_foot_m: [b.value(0.5), b.value(0.5)],
        swing: if b.u8() & 1 == 0 {
            Side::Left
        } else {
            Side::Right
        },
        step_ref_m: [b.value(1.0), b.value(1.0)],
        mode: match b.u8() % 3 {
            0 => StepMode::NoStep,
            1 => StepMode::Step,
            _ => StepMode::Landed,
        },
        region: match b.u8() % 3 {
            0 => StepRegion::Side,
            1 => StepRegion::CrossFront,
            _ => StepRegion::CrossBehind,
        },
        elapsed_s: b.value(2.0),
    }
}

fn assert_finite<T: Real, const V: usize>(p: &Plan<T, V>) {
    let all = p
        .footstep_m
        .iter()
        .chain(p.second_footstep_m.iter().flatten())
        .chain(p.cop_m.iter().flatten())
        .chain(p.com_m.iter().flatten())
        .chain(p.com_vel_mps.iter().flatten())
        .chain(p.cop_increment_m.iter().flatten())
        .chain(p.decision.iter().flatten())
        .chain(&p.objective);
    for v in all {
        assert!(v.is_finite(), "a non-finite number in a plan: {p:?}");
    }
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data);
    let req = request(&mut b);
    let f32_req = firmware::pil::cast_request::<f32>(&req);
    if let Ok(p) = StepPlanner::<f64>::new().plan(&req) {
        assert_finite(&p);
    }
    if let Ok(p) = StepPlanner2::<f64>::new().plan(&req) {
        assert_finite(&p);
    }
    if let Ok(p) = StepPlanner::<f32>::new().plan(&f32_req) {
        assert_finite(&p);
    }
});
