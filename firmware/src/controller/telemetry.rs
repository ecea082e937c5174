//! Stage 8, telemetry: what the tick did, for logs, plots and the PIL comparison.

use super::Controller;
use super::estimate::Estimate;
use super::references::References;
use crate::mpc::PlannerFloat;
use crate::wbc::math3::yaw_of;

impl<P: PlannerFloat> Controller<P> {
    /// Stage 8: records the tick.
    pub(super) fn record(&mut self, e: &Estimate, r: &References, ik_ok: bool, contact_ok: bool) {
        let f = &self.base.foot_world;
        let feet = [[f[0].pos[0], f[0].pos[1]], [f[1].pos[0], f[1].pos[1]]];
        let footstep = self.plan.map_or([f32::NAN; 2], |p| p.footstep);
        let tm = &mut self.telemetry;
        tm.phase = self.machine.phase;
        tm.com = e.com.into();
        tm.com_vel = e.com_vel.into();
        tm.kalman = e.kf;
        tm.cop_measured = e.cop.unwrap_or([f32::NAN; 2]);
        tm.cop_desired = self.last_cop_des;
        tm.capture_point = e.xi;
        tm.trigger_capture = e.xi_step;
        tm.swing = self.machine.swing;
        tm.region = self.region;
        tm.com_ref = r.target.com.into();
        tm.footstep = footstep;
        tm.feet = feet;
        tm.feet_yaw = [yaw_of(&f[0].rot), yaw_of(&f[1].rot)];
        tm.steps = self.machine.steps;
        tm.contact_ok = contact_ok;
        tm.ik_ok = ik_ok;
        tm.isolated = self.stuck_valve.map_or(0, |j| 1 << j);
    }
}
