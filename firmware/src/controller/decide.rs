//! Stage 2, the step decision: the stepping state machine (paper Fig. 6) advanced on the swing
//! foot's load, its events (swing trajectory, touchdown, back to standing), which foot is the
//! estimator's fixed foot, the trigger (`stepping::step_needed`) and the plans it starts, and
//! the replans during the step.

use super::estimate::Estimate;
use super::{
    BALANCE_DT_S, CLOSING_STEP_TICKS, Controller, LANDING_SETTLE_TICKS, LIFTED_M, LIFTED_TICKS,
    RETARGET_UNTIL, TickClock,
};
use crate::generated as g;
use crate::mpc::{PlannerFloat, StepRegion, StepSchedule};
use crate::stepping::{
    Event, StepPhase, SwingTrajectory, TriggerRegion, choose_swing, lookahead_for, step_needed,
};

/// [`Controller::swing_foot_airborne`]'s least travel to the footstep (m).
const EARLY_SWING_TRAVEL_M: f32 = g::EARLY_SWING_TRAVEL_M as f32;

impl<P: PlannerFloat> Controller<P> {
    /// Stage 2: state machine, events, trigger and (re)plans.
    /// The trigger and the plans (`stand_decision`, `replan_step`) are counted on `clock` into
    /// the PR-MPC stage.
    pub(super) fn decide_step<C: TickClock>(&mut self, e: &Estimate, clock: &mut C) {
        let t = self.tuning;
        let frame = self.frame;
        let sw = self.machine.swing.index();
        let mut ev = self.machine.tick(BALANCE_DT_S, frame.feet[sw].force_n[2]);
        if ev == Event::None && self.swing_foot_airborne(e) {
            ev = self.machine.airborne();
        }
        match ev {
            Event::Entered(StepPhase::Swing) => {
                let target = self
                    .plan
                    .map_or([e.est.soles[sw].pos[0], e.est.soles[sw].pos[1]], |p| {
                        p.footstep
                    });
                let start = self.ik_sole(self.machine.swing).pos;
                self.swing = SwingTrajectory::new(
                    start.into(),
                    [target[0], target[1], 0.0],
                    t.swing_height_m,
                    self.machine.swing_duration(),
                );
            }
            Event::Entered(StepPhase::Touch) => {
                // The foot is down where it is (only with contact evidence): it becomes a known,
                // fixed foot. Without contact it stays unknown until contact is measured.
                self.landing_unconfirmed = Some(self.machine.swing);
            }
            Event::Entered(StepPhase::Stand) => {
                self.stand_ticks = 0;
                self.outside_hull_ticks = 0;
                self.plan = None;
            }
            _ => {}
        }
        if self.machine.phase == StepPhase::Stand {
            self.stand_ticks = self.stand_ticks.saturating_add(1);
            self.watch_stance_lift(e);
        }
        if let Some(side) = self.landing_unconfirmed {
            let i = side.index();
            if frame.feet[i].force_n[2] > self.machine.timing.contact_n {
                self.base.set_foot(side, &e.est.soles[i]);
                self.landing_unconfirmed = None;
                self.landing_settle = Some((side, LANDING_SETTLE_TICKS));
            }
        }
        self.settle_landed_foot(e);
        let t0 = clock.now();
        if self.machine.phase == StepPhase::Stand {
            self.alternatives = [None; 2];
            self.stand_decision(e);
        } else if t.replan_every_ticks > 0
            && self.ticks.is_multiple_of(t.replan_every_ticks)
            && matches!(
                self.machine.phase,
                StepPhase::Shift | StepPhase::Lift | StepPhase::Swing
            )
        {
            self.replan_step();
        } else if self.machine.phase == StepPhase::Shift {
            self.try_alternative(e);
        } else {
            self.alternatives = [None; 2];
        }
        self.stage_counts[2] = clock.now().wrapping_sub(t0);
    }

    /// In the weight shift (or LIFT), with [`super::Tuning::early_swing`]: the swing foot is
    /// unloaded and more than [`LIFTED_M`] above the stance foot's floor, so the body's motion
    /// has already lifted it (the rear foot of a long step, as the COM runs on over the front
    /// foot). Holding it at its record until the planned lift-off would pull it back down onto
    /// a floor that is by then out of the leg's reach: the rear leg ran into its hip-extension
    /// and knee stops, and the straight leg, loaded with 1.1 kN, pushed the COM on from 0.43 to
    /// 0.64 m/s into a fall (docs/results/stepping.md, fix 8). Only when its footstep is more
    /// than [`EARLY_SWING_TRAVEL_M`] away: nearer, holding it at its record puts it down where
    /// the plan wants it.
    fn swing_foot_airborne(&self, e: &Estimate) -> bool {
        if !self.tuning.early_swing
            || !matches!(self.machine.phase, StepPhase::Shift | StepPhase::Lift)
        {
            return false;
        }
        let sw = self.machine.swing;
        let i = sw.index();
        let floor = self.base.foot_world[sw.other().index()].pos[2];
        let unloaded = self.frame.feet[i].force_n[2] < self.machine.timing.unload_n;
        let sole = e.est.soles[i].pos;
        let travel = self.plan.map_or(0.0, |p| {
            let (dx, dy) = (p.footstep[0] - sole[0], p.footstep[1] - sole[1]);
            libm::sqrtf(dx * dx + dy * dy)
        });
        unloaded && sole[2] - floor > LIFTED_M && travel > EARLY_SWING_TRAVEL_M
    }

    /// Standing: the foot that is not the estimator's anchor can be lifted off the ground by the
    /// legs' motion when the contact solve gives it no load (after a long step the rear foot
    /// carries nothing while the COM is braked over the front foot) and, standing, slid by a
    /// push that tips the robot onto the other foot. Unloaded and more than [`LIFTED_M`] above
    /// the floor, or (standing, not settling after a step) more than [`LIFTED_M`] from its
    /// record across the floor, for [`LIFTED_TICKS`] ticks (not a bounce at touchdown), it is no
    /// longer where it was recorded: its pose becomes unknown, as after an unconfirmed
    /// touchdown, and is recorded anew when it measures contact again (the estimate never jumps
    /// to a stale foot record: a torso push that slid the unloaded foot 6.6 cm once made the
    /// COM estimate jump as far when that foot became the fixed one).
    fn watch_stance_lift(&mut self, e: &Estimate) {
        let other = self.fixed_foot.other();
        let i = other.index();
        let unloaded = self.frame.feet[i].force_n[2] < self.machine.timing.unload_n;
        let floor = self.base.foot_world[self.fixed_foot.index()].pos[2];
        let (sole, record) = (e.est.soles[i].pos, self.base.foot_world[i].pos);
        let (dx, dy) = (sole[0] - record[0], sole[1] - record[1]);
        // Standing (not settling after a step: there the rear foot is dragged as the COM is
        // braked, and the closing step takes care of it) a foot that slid while unloaded is no
        // longer where it was recorded either.
        let settling = self.stand_ticks < CLOSING_STEP_TICKS;
        let slid = !settling && dx * dx + dy * dy > LIFTED_M * LIFTED_M;
        let off = unloaded && (sole[2] - floor > LIFTED_M || slid);
        self.lifted_ticks = if off {
            self.lifted_ticks.saturating_add(1)
        } else {
            0
        };
        if self.landing_unconfirmed.is_none() && self.lifted_ticks >= LIFTED_TICKS {
            self.landing_unconfirmed = Some(other);
        }
    }

    /// Standing: keep the more loaded foot fixed, and start a step when the trigger's capture
    /// point leaves the support.
    fn stand_decision(&mut self, e: &Estimate) {
        let t = self.tuning;
        let frame = self.frame;
        // In double support the fixed foot is the more loaded one (with a hysteresis). The new
        // fixed foot is recorded where the kinematics from the old one put it now, so the
        // estimate stays continuous even if that foot slid while it carried little (a rear foot
        // that slid 13 cm forward after a long step, then took the load, moved the COM estimate
        // 13 cm at each switch and the robot swayed ±6 cm to the end of the run).
        let (fixed, other) = (self.fixed_foot, self.fixed_foot.other());
        let hysteresis = g::FIXED_FOOT_HYSTERESIS_N as f32;
        if frame.feet[other.index()].force_n[2] > frame.feet[fixed.index()].force_n[2] + hysteresis
            && self.landing_unconfirmed.is_none()
        {
            self.base.set_foot(other, &e.est.soles[other.index()]);
            self.fixed_foot = other;
        }
        let f = &self.base.foot_world;
        // (`stand_ticks` restarts only when a step ends; it starts saturated.)
        let settling = self.stand_ticks < CLOSING_STEP_TICKS;
        let margin = if settling {
            t.settling_margin_m
        } else {
            t.step_margin_m
        }
        .map(|m| -m);
        let region = TriggerRegion::new(
            [[f[0].pos[0], f[0].pos[1]], [f[1].pos[0], f[1].pos[1]]],
            [g::COP_HALF_LENGTH_M as f32, g::COP_HALF_WIDTH_M as f32],
            margin,
        );
        // Outside the box a step starts at once; outside the hull only, once it has stayed out
        // for the dwell (`Tuning::hull_dwell_ticks`). The hull is not tested when it is off.
        self.outside_hull_ticks = if t.hull_trigger && step_needed(e.xi_step, &region, true) {
            self.outside_hull_ticks.saturating_add(1)
        } else {
            0
        };
        let needed =
            step_needed(e.xi_step, &region, false) || self.outside_hull_ticks > t.hull_dwell_ticks;
        // Settling after a step, a foot that lifted off steps even when the capture point is
        // inside the support (the closing step: it supports nothing where it is). Not while
        // standing otherwise: a sideways push lifts the upwind foot, and stepping it inward
        // would be wrong.
        let lifted = settling && self.landing_unconfirmed.is_some();
        if !(needed || lifted) || self.steps_begun >= t.max_steps {
            return;
        }
        let lateral = e.xi_step[1] - self.feet_mid()[1];
        // Settling after a step the feet alternate: the foot that just landed carries the COM
        // the step caught (stepping it again would take that support away), and the other one
        // is the foot that lifts off behind a long step. Otherwise the foot on the side the
        // capture point leaves to.
        let swing = if settling {
            self.machine.swing.other()
        } else {
            choose_swing(
                lateral,
                [frame.feet[0].force_n[2], frame.feet[1].force_n[2]],
                [f[0].pos[1], f[1].pos[1]],
            )
        };
        self.machine.begin_step(swing);
        self.fixed_foot = swing.other();
        self.region = StepRegion::Side;
        let lookahead = lookahead_for(t.lookahead, t.max_steps - self.steps_begun);
        self.steps_begun = self.steps_begun.saturating_add(1);
        self.choose_timing(lookahead);
        if !self.plan_step(0.0, lookahead) {
            self.machine.stand();
            return;
        }
        // Cross-over steps, in front of and behind the stance foot: planned in the next ticks
        // (one plan a tick). The other foot crossing over; settling after a step, whose foot is
        // fixed, that foot crossing over (the support moving on the way the first step moved
        // it), unless it only closes up.
        if t.cross_over && (needed || !settling) {
            let crossing = if settling { swing } else { swing.other() };
            self.alternatives = [
                Some((crossing, StepRegion::CrossFront)),
                Some((crossing, StepRegion::CrossBehind)),
            ];
        }
    }

    /// In the weight shift of a step that just began: plans the next footstep region still to
    /// be tried ([`Controller::alternatives`]) from the current state, and if it costs less than
    /// the active plan, restarts the step with that swing foot and region on that plan (a tick
    /// or two into the shift, before the weight has moved). A region on the far side of the
    /// stance foot from the trigger's capture point is not planned: with the capture point ahead
    /// of the stance foot's front edge (behind its heel) the COP cannot hold it back, it runs on
    /// through the swing, and a footstep behind (in front of) the stance foot cannot catch it
    /// (that plan's cost was 7 orders of magnitude over the side step's in the forward demo
    /// push, and its cold solve the slowest plan of the run).
    fn try_alternative(&mut self, e: &Estimate) {
        let Some(slot) = self.alternatives.iter_mut().find(|a| a.is_some()) else {
            return;
        };
        let Some((swing, region)) = slot.take() else {
            return;
        };
        let ahead = e.xi_step[0] - self.base.foot_world[swing.other().index()].pos[0];
        let half = g::COP_HALF_LENGTH_M as f32;
        let hopeless = match region {
            StepRegion::CrossBehind => ahead > half,
            StepRegion::CrossFront => ahead < -half,
            StepRegion::Side => false,
        };
        if hopeless {
            return;
        }
        let lookahead = self.plan.map_or(1, |p| p.lookahead);
        let Some(c) = self.plan_candidate(0.0, lookahead, swing, region) else {
            return;
        };
        if c.optimal && c.cost < self.plan_cost {
            self.machine.begin_step(swing);
            self.fixed_foot = swing.other();
            self.region = region;
            self.commit_plan(c);
        }
    }

    /// Online step timing: solves the step's plan for every candidate swing duration and takes
    /// the schedule of the cheapest optimal one (both axes' objectives; their constant terms are
    /// the same for every candidate) for the planners and the state machine. Without candidates
    /// the configured schedule stays.
    fn choose_timing(&mut self, lookahead: u8) {
        let base = self.tuning.schedule;
        let mut best: Option<(f64, StepSchedule)> = None;
        for s in self.tuning.swing_candidates_s {
            if s.is_nan() || s <= 0.0 {
                continue;
            }
            let cand = StepSchedule {
                liftoff_s: base.liftoff_s,
                touchdown_s: base.liftoff_s + s as f64,
            };
            if self.set_schedule(cand).is_err() {
                continue;
            }
            if let Some(cost) = self.plan_cost(lookahead)
                && best.is_none_or(|(c, _)| cost < c)
            {
                best = Some((cost, cand));
            }
        }
        let chosen = best.map_or(base, |(_, s)| s);
        if self.set_schedule(chosen).is_err() {
            let _ = self.set_schedule(base);
        }
    }

    /// During SHIFT, LIFT and SWING: replan from the estimated state (cold, as every plan:
    /// [`Controller::plan_candidate`]); the swing foot follows the new footstep until it starts
    /// its descent (later the leg could not reach a moved target anyway).
    fn replan_step(&mut self) {
        let elapsed = self.machine.t_step;
        let lookahead = self.plan.map_or(1, |p| p.lookahead);
        if self.plan_step(elapsed, lookahead) && self.machine.phase == StepPhase::Swing {
            let ts = elapsed - self.machine.swing_start_s;
            if let Some(p) = self.plan
                && ts < RETARGET_UNTIL * self.swing.duration()
            {
                self.swing.retarget(ts, p.footstep);
            }
        }
    }

    /// A foot that just landed may still slide before it stops: for the settling ticks after its
    /// first contact it is recorded again where the kinematics from the fixed foot put it (the
    /// fixed foot itself needs no update).
    fn settle_landed_foot(&mut self, e: &Estimate) {
        let Some((side, left)) = self.landing_settle else {
            return;
        };
        if left == 0 || self.landing_unconfirmed == Some(side) {
            self.landing_settle = None;
            return;
        }
        if side != self.fixed_foot {
            self.base.set_foot(side, &e.est.soles[side.index()]);
        }
        self.landing_settle = Some((side, left - 1));
    }
}
