//! When and how to step: the LIPM's analytic stability regions (paper Fig. 2), the stepping state
//! machine (Fig. 6) and the quintic COM and swing-foot trajectories (Sec. IV-D).

use hal::Side;

/// Capture point ξ = c + ċ/ω + f/(mω²): where the COP must sit to bring the COM to rest under a
/// constant external force f.
pub fn capture_point(c: f32, cd: f32, f: f32, omega: f32, mass: f32) -> f32 {
    c + cd / omega + f / (mass * omega * omega)
}

/// The no-step region (Fig. 2): the LIPM can stop without stepping iff the capture point lies in
/// the COP range [cop_min, cop_max].
pub fn no_step_recoverable(xi: f32, cop_min: f32, cop_max: f32) -> bool {
    xi >= cop_min && xi <= cop_max
}

/// Largest instantaneous impulse (N·s) survivable without a step from rest with the COM over the
/// ankle and COP reach `delta`: I = mωΔ.
pub fn max_impulse_no_step(mass: f32, omega: f32, delta: f32) -> f32 {
    mass * omega * delta
}

/// Largest impulse (N·s) of a constant-force pulse of length `tp` survivable without a step from
/// rest, COP held at the edge `delta`: I = mω²Δ·T_p·e^{ωT_p}/(e^{ωT_p} − 1).
pub fn max_pulse_impulse_no_step(mass: f32, omega: f32, delta: f32, tp: f32) -> f32 {
    if tp <= 0.0 {
        return max_impulse_no_step(mass, omega, delta);
    }
    let e = libm::expf(omega * tp);
    mass * omega * omega * delta * tp * e / (e - 1.0)
}

/// Where to step (one step, COP held at `cop` during a stance of length `t`, constant force
/// giving offset b = f/(mω²)): p = c_p + (ξ₀ − c_p + b)·e^{ωT}, with ξ₀ = c + ċ/ω.
pub fn step_location(cop: f32, xi0: f32, b: f32, omega: f32, t: f32) -> f32 {
    cop + (xi0 - cop + b) * libm::expf(omega * t)
}

/// N-step capturability with a finite foot (Koolen et al. 2012): the largest capture-point offset
/// from the stance foot recoverable in `n` steps with COP reach `r`, max step length `l` and
/// minimum step time `dt`: d₀ = r, d_n = (d_{n−1} − r + l)e^{−ωΔt} + r. `n` is capped at 16.
pub fn n_step_capture_offset(r: f32, l: f32, omega: f32, dt: f32, n: usize) -> f32 {
    let mut d = r;
    let decay = libm::expf(-omega * dt);
    for _ in 0..n.min(16) {
        d = (d - r + l) * decay + r;
    }
    d
}

/// The step trigger's region: each foot's COP range (`feet`, (x, y) each; Δ = `half` about it),
/// enlarged per axis by `margin` (m). A step is needed when the trigger's capture point leaves it
/// ([`step_needed`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriggerRegion {
    /// The feet's centres (x, y) (m).
    pub feet: [[f32; 2]; 2],
    /// Half extents (x, y) of each foot's rectangle, Δ plus the margin (m).
    pub half: [f32; 2],
}

impl TriggerRegion {
    /// The region of `feet` with COP range `half` enlarged by `margin` (per axis, m).
    pub fn new(feet: [[f32; 2]; 2], half: [f32; 2], margin: [f32; 2]) -> Self {
        TriggerRegion {
            feet,
            half: [half[0] + margin[0], half[1] + margin[1]],
        }
    }

    /// The box over both feet's rectangles, per axis ([lo, hi] in x, then y).
    pub fn bounding_box(&self) -> [[f32; 2]; 2] {
        let f = &self.feet;
        [0, 1].map(|a| {
            [
                f[0][a].min(f[1][a]) - self.half[a],
                f[0][a].max(f[1][a]) + self.half[a],
            ]
        })
    }

    /// Whether `xi` is inside [`TriggerRegion::bounding_box`].
    pub fn box_contains(&self, xi: [f32; 2]) -> bool {
        let b = self.bounding_box();
        (0..2).all(|a| xi[a] >= b[a][0] && xi[a] <= b[a][1])
    }

    /// Whether `xi` is inside the convex hull of the two feet's rectangles. The rectangles are
    /// translates of one, so their hull is that rectangle swept along the segment between the
    /// feet: `xi` is inside when some t ∈ [0, 1] has |xi − (f₀ + t(f₁ − f₀))| ≤ half on both
    /// axes, an intersection of two intervals of t. For feet side by side (the same x) it is
    /// the bounding box; for a diagonal stance it leaves out the box's two empty corners, where
    /// no COP can hold the capture point. A NaN capture point or foot record is outside (f32
    /// `max`/`min` would skip a NaN bound), and so is everything for a negative or NaN extent.
    pub fn hull_contains(&self, xi: [f32; 2]) -> bool {
        let finite = |p: &[f32; 2]| p[0].is_finite() && p[1].is_finite();
        if !(finite(&xi) && self.feet.iter().all(finite)) {
            return false;
        }
        let (mut lo, mut hi) = (0.0f32, 1.0f32);
        for a in 0..2 {
            let (h, r, d) = (
                self.half[a],
                xi[a] - self.feet[0][a],
                self.feet[1][a] - self.feet[0][a],
            );
            if h.is_nan() || h < 0.0 {
                return false;
            }
            if d.abs() < 1e-6 {
                if r.abs() > h {
                    return false;
                }
            } else {
                let (t0, t1) = ((r - h) / d, (r + h) / d);
                lo = lo.max(t0.min(t1));
                hi = hi.min(t0.max(t1));
            }
        }
        lo <= hi
    }
}

/// Whether the capture point `xi` (x, y) has left `region`: its feet's convex hull (`hull`), or
/// (not `hull`) its per-axis box. A NaN capture point counts as outside: stepping is the safe
/// response to an unknown state.
pub fn step_needed(xi: [f32; 2], region: &TriggerRegion, hull: bool) -> bool {
    !if hull {
        region.hull_contains(xi)
    } else {
        region.box_contains(xi)
    }
}

/// Which foot steps: the one on the side the capture point left toward (`lateral`, its offset
/// from the feet's midpoint, beyond 2 cm; the foot further that way by `feet_y`, left and right,
/// which after a cross-over step is not the foot of that side), else the less loaded one (`fz`:
/// left, right normal forces, N) for a push along the feet.
pub fn choose_swing(lateral: f32, fz: [f32; 2], feet_y: [f32; 2]) -> Side {
    if lateral.abs() > 0.02 {
        if (lateral > 0.0) == (feet_y[0] >= feet_y[1]) {
            Side::Left
        } else {
            Side::Right
        }
    } else if fz[0] < fz[1] {
        Side::Left
    } else {
        Side::Right
    }
}

/// Footsteps to look ahead for a step: two (if asked for) only while at least two of the
/// allowed steps remain, so the last allowed step is planned to stop.
pub fn lookahead_for(asked: u8, remaining_steps: u32) -> u8 {
    if asked >= 2 && remaining_steps >= 2 {
        2
    } else {
        1
    }
}

/// A quintic polynomial segment p(t), t ∈ [0, T], matching position, velocity and acceleration at
/// both ends.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quintic {
    c: [f32; 6],
    duration: f32,
}

impl Quintic {
    /// The segment from (p0, v0, a0) to (p1, v1, a1) over `t` seconds (t ≤ 0 holds p1).
    pub fn new(p0: [f32; 3], p1: [f32; 3], t: f32) -> Quintic {
        if t.is_nan() || t <= 1e-6 {
            return Quintic {
                c: [p1[0], 0.0, 0.0, 0.0, 0.0, 0.0],
                duration: 0.0,
            };
        }
        let [x0, v0, a0] = p0;
        let [x1, v1, a1] = p1;
        let (t2, t3) = (t * t, t * t * t);
        let (t4, t5) = (t3 * t, t3 * t2);
        let c3 =
            (20.0 * (x1 - x0) - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / (2.0 * t3);
        let c4 = (-30.0 * (x1 - x0) + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2)
            / (2.0 * t4);
        let c5 = (12.0 * (x1 - x0) - 6.0 * (v1 + v0) * t - (a0 - a1) * t2) / (2.0 * t5);
        Quintic {
            c: [x0, v0, 0.5 * a0, c3, c4, c5],
            duration: t,
        }
    }

    /// (position, velocity, acceleration) at `t`, clamped to [0, T] (held at the ends).
    pub fn eval(&self, t: f32) -> [f32; 3] {
        let t = crate::num::clamp_f32(t, 0.0, self.duration);
        let c = &self.c;
        let p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))));
        let v = c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5])));
        let a = 2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5]));
        [p, v, a]
    }

    /// Segment length (s).
    pub fn duration(&self) -> f32 {
        self.duration
    }
}

/// Knots of the COM spline: the current state and the plan's N samples.
pub const COM_KNOTS: usize = crate::mpc::planner::N_HORIZON + 1;

/// The COM reference through the plan's samples: one quintic per interval matching the planned
/// position, velocity and LIPM acceleration at each sample, so position, velocity and
/// acceleration are continuous.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ComSpline {
    seg: [[Quintic; COM_KNOTS - 1]; 2],
    step_s: f32,
}

impl ComSpline {
    /// From knots (position, velocity, acceleration) per axis, every `step_s` seconds.
    pub fn new(knots: &[[[f32; 3]; COM_KNOTS]; 2], step_s: f32) -> ComSpline {
        let mut s = ComSpline {
            seg: [[Quintic::default(); COM_KNOTS - 1]; 2],
            step_s,
        };
        for a in 0..2 {
            for k in 0..COM_KNOTS - 1 {
                s.seg[a][k] = Quintic::new(knots[a][k], knots[a][k + 1], step_s);
            }
        }
        s
    }

    /// (position, velocity, acceleration) per axis at `t` s after the first knot; held at the
    /// last knot past the end.
    pub fn eval(&self, t: f32) -> [[f32; 3]; 2] {
        let k = if self.step_s > 0.0 && t > 0.0 {
            ((t / self.step_s) as usize).min(COM_KNOTS - 2)
        } else {
            0
        };
        let local = t - k as f32 * self.step_s;
        [self.seg[0][k].eval(local), self.seg[1][k].eval(local)]
    }
}

/// The swing foot's path: quintic in x and y from lift-off to the footstep, and in z up to the
/// swing height and down again (two quintics), each starting and ending at rest. A replan moves
/// the footstep mid-swing with [`SwingTrajectory::retarget`]: x and y continue from where and how
/// fast the foot is going (position, velocity and acceleration continuous); z is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwingTrajectory {
    xy: [Quintic; 2],
    /// Swing time the x/y quintics start at (0, or the time of the last retarget).
    xy_start: f32,
    up: Quintic,
    down: Quintic,
    z_end: f32,
    duration: f32,
}

impl SwingTrajectory {
    /// From `start` (x, y, z) to `end` over `duration` s, clearing `height` above the higher end.
    /// The foot rises for the first [`SWING_XY_DELAY`] of the swing before it travels, so a toe
    /// that the stance leg's lean brings close to the floor does not stub.
    pub fn new(start: [f32; 3], end: [f32; 3], height: f32, duration: f32) -> SwingTrajectory {
        let top = start[2].max(end[2]) + height;
        let half = 0.5 * duration;
        let delay = SWING_XY_DELAY * duration;
        SwingTrajectory {
            xy: [
                Quintic::new([start[0], 0.0, 0.0], [end[0], 0.0, 0.0], duration - delay),
                Quintic::new([start[1], 0.0, 0.0], [end[1], 0.0, 0.0], duration - delay),
            ],
            xy_start: delay,
            up: Quintic::new([start[2], 0.0, 0.0], [top, 0.0, 0.0], half),
            down: Quintic::new([top, 0.0, 0.0], [end[2], 0.0, 0.0], half),
            z_end: end[2],
            duration,
        }
    }

    /// Moves the footstep to `end` (x, y) from swing time `t` on: the x/y quintics restart from
    /// their state at `t` and reach `end` at rest at the original end of the swing. Past the end
    /// of the swing nothing changes.
    pub fn retarget(&mut self, t: f32, end: [f32; 2]) {
        let t = t.max(self.xy_start);
        let left = self.duration - t;
        if left.is_nan() || left <= 1e-3 || !end.iter().all(|v| v.is_finite()) {
            return;
        }
        let now = [
            self.xy[0].eval(t - self.xy_start),
            self.xy[1].eval(t - self.xy_start),
        ];
        self.xy = [0, 1].map(|a| Quintic::new(now[a], [end[a], 0.0, 0.0], left));
        self.xy_start = t;
    }

    /// (position, velocity, acceleration) per axis x, y, z at `t` s after lift-off.
    pub fn eval(&self, t: f32) -> [[f32; 3]; 3] {
        let half = 0.5 * self.duration;
        let z = if self.duration <= 0.0 {
            [self.z_end, 0.0, 0.0]
        } else if t < half {
            self.up.eval(t)
        } else {
            self.down.eval(t - half)
        };
        let txy = t - self.xy_start;
        [self.xy[0].eval(txy), self.xy[1].eval(txy), z]
    }

    /// Duration (s).
    pub fn duration(&self) -> f32 {
        self.duration
    }
}

/// Part of the swing during which the foot only rises, before it travels in x and y.
pub const SWING_XY_DELAY: f32 = crate::generated::SWING_XY_DELAY as f32;

/// Phase of the stepping state machine (Fig. 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepPhase {
    /// Double support, balancing without a step (the no-step region).
    #[default]
    Stand,
    /// Initial double support of a step: shifting the weight onto the stance foot.
    Shift,
    /// Twilight: unloading the swing foot.
    Lift,
    /// Single support, the swing foot in the air.
    Swing,
    /// Twilight: loading the foot that touched down.
    Touch,
}

impl StepPhase {
    /// The phase's number in Fig. 6's order (0-4): its code on the PIL link and in the run logs.
    pub const fn number(self) -> u8 {
        match self {
            StepPhase::Stand => 0,
            StepPhase::Shift => 1,
            StepPhase::Lift => 2,
            StepPhase::Swing => 3,
            StepPhase::Touch => 4,
        }
    }
}

/// Timing of the state machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTiming {
    /// Planned start of single support after the step begins (s).
    pub liftoff_s: f32,
    /// Planned touchdown after the step begins (s).
    pub touchdown_s: f32,
    /// Length of the LIFT and TOUCH twilight phases (s).
    pub twilight_s: f32,
    /// Extra time SHIFT may take past the planned lift-off while the swing foot is still loaded.
    pub max_extra_shift_s: f32,
    /// The swing foot counts as unloaded below this normal force (N).
    pub unload_n: f32,
    /// The swing foot counts as touching down above this normal force (N).
    pub contact_n: f32,
    /// Touchdown by contact is accepted only after this fraction of the swing.
    pub min_swing_fraction: f32,
    /// How long past the planned touchdown the swing may go on reaching for the ground while no
    /// contact force is measured (s); then TOUCH is entered anyway (the controller still treats
    /// the foot as fixed only once it measures contact).
    pub max_late_touchdown_s: f32,
}

/// Why a [`StepTiming`] was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimingError {
    /// A time is negative or not finite, the twilight is zero, or the touchdown is not after
    /// the lift-off.
    BadTime,
    /// A force threshold is negative or not finite, or `unload_n` is not below `contact_n`.
    BadThreshold,
    /// `min_swing_fraction` is outside 0..=1.
    BadFraction,
}

impl StepTiming {
    /// Checks the timing: what the state machine needs to visit every phase in order.
    pub fn validate(&self) -> Result<(), TimingError> {
        let times = [
            self.liftoff_s,
            self.touchdown_s,
            self.twilight_s,
            self.max_extra_shift_s,
            self.max_late_touchdown_s,
        ];
        if times.iter().any(|t| !t.is_finite() || *t < 0.0)
            || self.twilight_s <= 0.0
            || self.touchdown_s <= self.liftoff_s
        {
            return Err(TimingError::BadTime);
        }
        let forces = [self.unload_n, self.contact_n];
        if forces.iter().any(|f| !f.is_finite() || *f < 0.0) || self.unload_n >= self.contact_n {
            return Err(TimingError::BadThreshold);
        }
        if !(0.0..=1.0).contains(&self.min_swing_fraction) {
            return Err(TimingError::BadFraction);
        }
        Ok(())
    }
}

/// What happened in a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Nothing changed.
    None,
    /// The phase changed to this one.
    Entered(StepPhase),
}

/// The stepping state machine: clock-driven with contact-force transitions. Lift-off may be
/// delayed while the weight is still shifting; touchdown is declared on measured contact (after
/// a minimum part of the swing), and without contact at most `max_late_touchdown_s` after the
/// planned time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMachine {
    /// Current phase.
    pub phase: StepPhase,
    /// Time since the step began (s).
    pub t_step: f32,
    /// Time the current phase began, on the step clock (s).
    pub t_phase: f32,
    /// The stepping foot.
    pub swing: Side,
    /// When the swing actually began (end of LIFT), on the step clock.
    pub swing_start_s: f32,
    /// Timing.
    pub timing: StepTiming,
    /// Steps completed since the last Stand.
    pub steps: u32,
}

impl StepMachine {
    /// Standing, with `timing`.
    pub fn new(timing: StepTiming) -> Self {
        StepMachine {
            phase: StepPhase::Stand,
            t_step: 0.0,
            t_phase: 0.0,
            swing: Side::Right,
            swing_start_s: 0.0,
            timing,
            steps: 0,
        }
    }

    /// Starts a step with `swing` (from Stand or at the end of a step: the clock is reset).
    pub fn begin_step(&mut self, swing: Side) {
        self.phase = StepPhase::Shift;
        self.swing = swing;
        self.t_step = 0.0;
        self.t_phase = 0.0;
        self.swing_start_s = self.timing.liftoff_s;
    }

    /// Back to Stand.
    pub fn stand(&mut self) {
        self.phase = StepPhase::Stand;
        self.steps = 0;
    }

    fn enter(&mut self, p: StepPhase) -> Event {
        self.phase = p;
        self.t_phase = self.t_step;
        Event::Entered(p)
    }

    /// Advances the clock by `dt` with the swing foot's measured normal force (N).
    pub fn tick(&mut self, dt: f32, swing_fz: f32) -> Event {
        if self.phase == StepPhase::Stand {
            return Event::None;
        }
        self.t_step += dt;
        let t = self.t_step;
        let tm = self.timing;
        let fz = if swing_fz.is_finite() { swing_fz } else { 0.0 };
        match self.phase {
            StepPhase::Stand => Event::None,
            StepPhase::Shift => {
                let planned = t >= tm.liftoff_s;
                let unloaded = fz < tm.unload_n;
                if (planned && unloaded) || t >= tm.liftoff_s + tm.max_extra_shift_s {
                    self.enter(StepPhase::Lift)
                } else {
                    Event::None
                }
            }
            StepPhase::Lift => {
                if t >= self.t_phase + tm.twilight_s {
                    self.swing_start_s = t;
                    self.enter(StepPhase::Swing)
                } else {
                    Event::None
                }
            }
            StepPhase::Swing => {
                let span = (tm.touchdown_s - self.swing_start_s).max(0.0);
                let frac = (t - self.swing_start_s) / span.max(1e-3);
                let contact = fz > tm.contact_n && frac >= tm.min_swing_fraction;
                if contact || t >= tm.touchdown_s + tm.max_late_touchdown_s {
                    self.enter(StepPhase::Touch)
                } else {
                    Event::None
                }
            }
            StepPhase::Touch => {
                if t >= self.t_phase + tm.twilight_s {
                    self.steps = self.steps.saturating_add(1);
                    self.phase = StepPhase::Stand;
                    Event::Entered(StepPhase::Stand)
                } else {
                    Event::None
                }
            }
        }
    }

    /// The swing foot is already off the floor in SHIFT or LIFT (the body's motion lifted it):
    /// there is no weight left to shift off it, so the swing begins now (from the other phases
    /// nothing changes).
    pub fn airborne(&mut self) -> Event {
        if matches!(self.phase, StepPhase::Shift | StepPhase::Lift) {
            self.swing_start_s = self.t_step;
            self.enter(StepPhase::Swing)
        } else {
            Event::None
        }
    }

    /// Length of the swing the trajectory should use, from the actual lift-off to the planned
    /// touchdown (s).
    pub fn swing_duration(&self) -> f32 {
        (self.timing.touchdown_s - self.swing_start_s).max(0.05)
    }

    /// Normal-force caps (left, right) as a fraction of the contact solve's largest normal force
    /// (twice the weight): the swing foot's cap falls from half (the whole weight) to
    /// [`SHIFT_END_FRACTION`] over SHIFT, so the weight moves onto the stance foot as planned, then
    /// to zero over LIFT; nothing in SWING; back to full over TOUCH.
    pub fn load_fraction(&self) -> [f32; 2] {
        let tw = self.timing.twilight_s.max(1e-3);
        let s = ((self.t_step - self.t_phase) / tw).clamp(0.0, 1.0);
        let shift_end = SHIFT_END_FRACTION;
        let shift = |t: f32| {
            let lift = self.timing.liftoff_s.max(1e-3);
            crate::num::clamp_f32(0.5 - (0.5 - shift_end) * (t / lift), shift_end, 0.5)
        };
        let swing = match self.phase {
            StepPhase::Stand => 1.0,
            StepPhase::Shift => shift(self.t_step),
            StepPhase::Lift => shift(self.t_phase) * (1.0 - s),
            StepPhase::Swing => 0.0,
            StepPhase::Touch => s,
        };
        match self.swing {
            Side::Left => [swing, 1.0],
            Side::Right => [1.0, swing],
        }
    }
}

/// The swing foot's load cap at the planned lift-off, as a fraction of the contact solve's
/// largest normal force (0.01 ≈ 2 % of the weight: 19 N, below the 40 N at which the foot
/// counts as unloaded, so lift-off is on time when the force loop tracks the cap).
pub const SHIFT_END_FRACTION: f32 = 0.01;

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: `p` is in the convex hull of `pts` when it is on the inner side (or on) of
    /// every line through two of them that has all of them on one side (a hull edge).
    fn in_hull_brute(p: [f32; 2], pts: &[[f32; 2]]) -> bool {
        let cross = |o: [f32; 2], a: [f32; 2], b: [f32; 2]| {
            (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
        };
        for &a in pts {
            for &b in pts {
                if a == b {
                    continue;
                }
                if pts.iter().all(|&q| cross(a, b, q) >= -1e-7) && cross(a, b, p) < -1e-5 {
                    return false;
                }
            }
        }
        true
    }

    #[test]
    fn the_hull_trigger_is_the_convex_hull_of_both_feet_and_the_box_is_not() {
        // A diagonal stance after a step back and out: left (−0.25, 0.20), right (0.02, −0.10).
        let feet = [[-0.25, 0.20], [0.02, -0.10]];
        let r = TriggerRegion::new(feet, [0.08, 0.04], [0.05, 0.0]);
        let h = r.half;
        let corners: [[f32; 2]; 8] = core::array::from_fn(|i| {
            let f = feet[i / 4];
            let (sx, sy) = ([-1.0, 1.0][i % 2], [-1.0, 1.0][(i / 2) % 2]);
            [f[0] + sx * h[0], f[1] + sy * h[1]]
        });
        let (mut inside, mut box_only) = (0, 0);
        for i in 0..41 {
            for j in 0..41 {
                let p = [-0.45 + 0.015 * i as f32, -0.25 + 0.0125 * j as f32];
                let brute = in_hull_brute(p, &corners);
                assert_eq!(r.hull_contains(p), brute, "{p:?}");
                inside += usize::from(brute);
                box_only += usize::from(r.box_contains(p) && !brute);
            }
        }
        assert!(inside > 200, "{inside} grid points inside");
        assert!(
            box_only > 150,
            "{box_only} grid points in the box's empty corners"
        );
        // The run that motivated it (stepping campaign seed 11, run 205): the capture point
        // behind and right of the diagonal stance is inside the box, outside the hull.
        assert!(r.box_contains([-0.283, 0.034]) && !r.hull_contains([-0.283, 0.034]));
        // A foot record that is not a number leaves nothing inside.
        let unknown = TriggerRegion::new([[f32::NAN, 0.2], feet[1]], [0.08, 0.04], [0.05, 0.0]);
        assert!(!unknown.hull_contains(feet[1]));
        // A negative extent (margins past Δ) is an empty region.
        let empty = TriggerRegion::new(feet, [0.08, 0.04], [0.0, -0.05]);
        assert!(!empty.hull_contains(feet[0]));
    }

    #[test]
    fn the_trigger_fires_outside_the_enlarged_support_and_picks_the_foot() {
        // Feet at (0, ±0.1), Δ = (0.08, 0.04), margins (0.05, 0.07): the region is x ∈ [−0.13,
        // 0.13], y ∈ [−0.21, 0.21], box and hull alike.
        let r = TriggerRegion::new([[0.0, 0.1], [0.0, -0.1]], [0.08, 0.04], [0.05, 0.07]);
        let b = r.bounding_box();
        assert!((b[0][0] + 0.13).abs() < 1e-6 && (b[0][1] - 0.13).abs() < 1e-6);
        assert!((b[1][0] + 0.21).abs() < 1e-6 && (b[1][1] - 0.21).abs() < 1e-6);
        for hull in [false, true] {
            assert!(!step_needed([0.12, 0.2], &r, hull));
            assert!(step_needed([0.14, 0.0], &r, hull));
            assert!(step_needed([0.0, -0.22], &r, hull));
            assert!(
                step_needed([f32::NAN, 0.0], &r, hull),
                "an unknown capture point steps"
            );
        }
        // Laterally the foot on the capture point's side; along the feet the less loaded one.
        let apart = [0.1, -0.1];
        assert_eq!(choose_swing(0.05, [400.0, 500.0], apart), Side::Left);
        assert_eq!(choose_swing(-0.05, [400.0, 500.0], apart), Side::Right);
        assert_eq!(choose_swing(0.01, [600.0, 300.0], apart), Side::Right);
        assert_eq!(choose_swing(0.01, [300.0, 600.0], apart), Side::Left);
        // Feet crossed (the left foot right of the right one): the foot further that way.
        let crossed = [-0.15, 0.05];
        assert_eq!(choose_swing(0.05, [400.0, 500.0], crossed), Side::Right);
        assert_eq!(choose_swing(-0.05, [400.0, 500.0], crossed), Side::Left);
        // Two footsteps ahead only while two steps remain.
        assert_eq!(lookahead_for(2, u32::MAX), 2);
        assert_eq!(lookahead_for(2, 2), 2);
        assert_eq!(lookahead_for(2, 1), 1);
        assert_eq!(lookahead_for(1, 5), 1);
    }

    const G: f32 = 9.80665;
    const Z0: f32 = 0.95;

    fn omega() -> f32 {
        libm::sqrtf(G / Z0)
    }

    /// LIPM rollout with the COP held at `cop` under force `f` (N) for `t_force`; returns the
    /// final (c, ċ) after `t_end`, fine Euler steps.
    fn lipm(c0: f32, v0: f32, cop: f32, f: f32, t_force: f32, t_end: f32) -> (f32, f32) {
        let (mut c, mut v) = (c0 as f64, v0 as f64);
        let w2 = (G / Z0) as f64;
        let dt = 1e-5;
        let n = (t_end as f64 / dt) as usize;
        for i in 0..n {
            let t = i as f64 * dt;
            let force = if t < t_force as f64 { f as f64 } else { 0.0 };
            let a = w2 * (c - cop as f64) + force / 95.0;
            v += a * dt;
            c += v * dt;
        }
        (c as f32, v as f32)
    }

    #[test]
    fn impulse_threshold_matches_the_lipm_rollout() {
        let (m, d) = (95.0, 0.08);
        let i = max_impulse_no_step(m, omega(), d);
        // Just below the threshold the COM (COP at the edge) comes back; just above it falls.
        for (scale, falls) in [(0.98, false), (1.02, true)] {
            let (c, _) = lipm(0.0, scale * i / m, d, 0.0, 0.0, 4.0);
            assert_eq!(c > d, falls, "scale {scale}: c = {c}");
        }
        let ip = max_pulse_impulse_no_step(m, omega(), d, 0.1);
        assert!(ip > i, "a spread pulse is easier to survive");
        for (scale, falls) in [(0.98, false), (1.02, true)] {
            let f = scale * ip / 0.1;
            let (c, _) = lipm(0.0, 0.0, d, f, 0.1, 4.0);
            assert_eq!(c > d, falls, "pulse scale {scale}: c = {c}");
        }
    }

    #[test]
    fn no_step_region_is_the_capture_point_interval() {
        let w = omega();
        assert!(no_step_recoverable(
            capture_point(0.0, 0.2, 0.0, w, 95.0),
            -0.08,
            0.08
        ));
        assert!(!no_step_recoverable(
            capture_point(0.0, 0.3, 0.0, w, 95.0),
            -0.08,
            0.08
        ));
        // A constant push forward shifts the capture point forward by f/(mω²).
        let b = capture_point(0.0, 0.0, 50.0, w, 95.0);
        assert!((b - 50.0 / (95.0 * w * w)).abs() < 1e-6);
    }

    #[test]
    fn step_location_brings_the_lipm_to_rest() {
        // Stance of 0.4 s with the COP at 0 from c = 0, ċ = 0.5; stepping to p then holding the
        // COP at p leaves the capture point on p: the COM converges to p.
        let w = omega();
        let t = 0.4;
        let p = step_location(0.0, 0.5 / w, 0.0, w, t);
        let (c, v) = lipm(0.0, 0.5, 0.0, 0.0, 0.0, t);
        assert!(
            (c + v / w - p).abs() < 1e-3,
            "capture point {} vs {p}",
            c + v / w
        );
    }

    #[test]
    fn n_step_offsets_grow_to_the_closed_form_limit() {
        let (r, l, w, dt) = (0.08, 0.55, omega(), 0.4);
        let d1 = n_step_capture_offset(r, l, w, dt, 1);
        assert!((d1 - (l * libm::expf(-w * dt) + r)).abs() < 1e-6);
        let inf = r + l / (libm::expf(w * dt) - 1.0);
        let d16 = n_step_capture_offset(r, l, w, dt, 16);
        assert!(d16 <= inf && inf - d16 < 1e-4, "{d16} vs {inf}");
        assert!(n_step_capture_offset(r, l, w, dt, 2) > d1);
    }

    #[test]
    fn quintic_matches_its_boundary_conditions() {
        let q = Quintic::new([0.1, -0.2, 0.5], [0.7, 0.3, -1.0], 0.4);
        let s = q.eval(0.0);
        let e = q.eval(0.4);
        for (got, want) in s
            .iter()
            .zip([0.1, -0.2, 0.5])
            .chain(e.iter().zip([0.7, 0.3, -1.0]))
        {
            assert!((got - want).abs() < 1e-4, "{got} vs {want}");
        }
        // Velocity is the derivative of position (central difference).
        let h = 1e-3;
        let fd = (q.eval(0.2 + h)[0] - q.eval(0.2 - h)[0]) / (2.0 * h);
        assert!((fd - q.eval(0.2)[1]).abs() < 1e-2);
    }

    #[test]
    fn com_spline_is_continuous_at_knots() {
        let mut knots = [[[0.0f32; 3]; COM_KNOTS]; 2];
        for k in 0..COM_KNOTS {
            let t = k as f32 * 0.2;
            knots[0][k] = [libm::sinf(t), libm::cosf(t), -libm::sinf(t)];
            knots[1][k] = [t * t, 2.0 * t, 2.0];
        }
        let s = ComSpline::new(&knots, 0.2);
        for k in 1..COM_KNOTS - 1 {
            let t = k as f32 * 0.2;
            let before = s.eval(t - 1e-4);
            let after = s.eval(t + 1e-4);
            for a in 0..2 {
                for d in 0..3 {
                    assert!(
                        (before[a][d] - after[a][d]).abs() < 5e-3,
                        "axis {a} derivative {d} jumps at knot {k}"
                    );
                }
            }
        }
        assert!((s.eval(0.5)[1][0] - 0.25).abs() < 1e-3);
    }

    #[test]
    fn swing_starts_and_ends_at_rest_and_clears_the_height() {
        let s = SwingTrajectory::new([0.0, -0.1, 0.0], [0.3, -0.12, 0.0], 0.05, 0.4);
        for t in [0.0, 0.4] {
            let e = s.eval(t);
            for a in e {
                assert!(a[1].abs() < 1e-4 && a[2].abs() < 1e-3, "{a:?} at {t}");
            }
        }
        assert!((s.eval(0.2)[2][0] - 0.05).abs() < 1e-5);
        assert!((s.eval(0.4)[0][0] - 0.3).abs() < 1e-5);
        let max_z = (0..=40)
            .map(|i| s.eval(i as f32 * 0.01)[2][0])
            .fold(0.0, f32::max);
        assert!(max_z <= 0.05 + 1e-5);
    }

    #[test]
    fn retargeting_mid_swing_is_smooth_and_lands_on_the_new_footstep() {
        let mut s = SwingTrajectory::new([0.0, -0.1, 0.0], [0.2, -0.1, 0.0], 0.05, 0.4);
        let t = 0.15;
        let before = s.eval(t);
        s.retarget(t, [0.45, -0.2]);
        let after = s.eval(t);
        for a in 0..3 {
            for d in 0..3 {
                assert!(
                    (before[a][d] - after[a][d]).abs() < 1e-4,
                    "axis {a} derivative {d}: {} -> {}",
                    before[a][d],
                    after[a][d]
                );
            }
        }
        let end = s.eval(0.4);
        assert!((end[0][0] - 0.45).abs() < 1e-5 && (end[1][0] + 0.2).abs() < 1e-5);
        assert!(
            end[0][1].abs() < 1e-4 && end[1][1].abs() < 1e-4,
            "lands at rest"
        );
        // No jump anywhere: 1 ms apart the position moves less than the top speed allows.
        let mut last = s.eval(t)[0][0];
        for i in 1..=250 {
            let p = s.eval(t + i as f32 * 1e-3)[0][0];
            assert!((p - last).abs() < 4e-3, "jump at {i} ms");
            last = p;
        }
        // Past the end nothing changes.
        let held = s;
        s.retarget(0.5, [1.0, 1.0]);
        assert_eq!(s, held);
    }

    fn timing() -> StepTiming {
        StepTiming {
            liftoff_s: 0.4,
            touchdown_s: 0.8,
            twilight_s: 0.03,
            max_extra_shift_s: 0.1,
            unload_n: 30.0,
            contact_n: 80.0,
            min_swing_fraction: 0.5,
            max_late_touchdown_s: 0.1,
        }
    }

    #[test]
    fn timing_validation_refuses_what_the_machine_cannot_run() {
        assert_eq!(timing().validate(), Ok(()));
        let bad = |f: fn(&mut StepTiming)| {
            let mut t = timing();
            f(&mut t);
            t.validate()
        };
        assert_eq!(bad(|t| t.twilight_s = 0.0), Err(TimingError::BadTime));
        assert_eq!(
            bad(|t| t.max_extra_shift_s = f32::NAN),
            Err(TimingError::BadTime)
        );
        assert_eq!(
            bad(|t| t.touchdown_s = t.liftoff_s),
            Err(TimingError::BadTime)
        );
        assert_eq!(
            bad(|t| t.max_late_touchdown_s = -0.1),
            Err(TimingError::BadTime)
        );
        assert_eq!(
            bad(|t| t.unload_n = t.contact_n),
            Err(TimingError::BadThreshold)
        );
        assert_eq!(
            bad(|t| t.contact_n = f32::INFINITY),
            Err(TimingError::BadThreshold)
        );
        assert_eq!(
            bad(|t| t.min_swing_fraction = 1.5),
            Err(TimingError::BadFraction)
        );
        assert_eq!(
            bad(|t| t.min_swing_fraction = f32::NAN),
            Err(TimingError::BadFraction)
        );
    }

    fn run(
        m: &mut StepMachine,
        until: f32,
        fz: impl Fn(f32) -> f32,
    ) -> heapless::Vec<(StepPhase, f32), 8> {
        let mut out = heapless::Vec::new();
        let dt = 0.0025;
        for _ in 0..((until / dt) as usize) {
            if let Event::Entered(p) = m.tick(dt, fz(m.t_step)) {
                let _ = out.push((p, m.t_step));
            }
        }
        out
    }

    #[test]
    fn clock_driven_step_visits_every_phase_in_order() {
        let mut m = StepMachine::new(timing());
        m.begin_step(Side::Right);
        // Foot unloads when asked, contact from the planned touchdown on.
        let ev = run(&mut m, 1.0, |t| if t >= 0.8 { 300.0 } else { 0.0 });
        let phases: heapless::Vec<StepPhase, 8> = ev.iter().map(|e| e.0).collect();
        assert_eq!(
            phases.as_slice(),
            &[
                StepPhase::Lift,
                StepPhase::Swing,
                StepPhase::Touch,
                StepPhase::Stand
            ]
        );
        assert!((ev[0].1 - 0.4).abs() < 0.003, "lift at the planned time");
        assert!(
            (ev[2].1 - 0.8).abs() < 0.006,
            "touchdown at the planned time"
        );
        assert_eq!(m.steps, 1);
    }

    #[test]
    fn touchdown_waits_for_contact_up_to_the_late_limit() {
        // Contact 50 ms late: TOUCH then, not at the planned time with the foot in the air.
        let mut m = StepMachine::new(timing());
        m.begin_step(Side::Right);
        let ev = run(&mut m, 1.2, |t| if t >= 0.85 { 300.0 } else { 0.0 });
        let touch = ev.iter().find(|e| e.0 == StepPhase::Touch).unwrap().1;
        assert!((touch - 0.85).abs() < 0.006, "touch at {touch}");
        // No contact at all: TOUCH at the late limit (the controller keeps the foot unknown).
        let mut m = StepMachine::new(timing());
        m.begin_step(Side::Right);
        let ev = run(&mut m, 1.2, |_| 0.0);
        let touch = ev.iter().find(|e| e.0 == StepPhase::Touch).unwrap().1;
        assert!((touch - 0.9).abs() < 0.006, "touch at {touch}");
    }

    #[test]
    fn liftoff_waits_while_the_foot_is_loaded_and_single_support_shrinks() {
        let mut m = StepMachine::new(timing());
        m.begin_step(Side::Left);
        // Still loaded until 0.45 s, contact again from the planned touchdown.
        let ev = run(&mut m, 1.0, |t| {
            if (0.45..0.8).contains(&t) { 0.0 } else { 200.0 }
        });
        assert!(
            (ev[0].1 - 0.45).abs() < 0.006,
            "lift delayed to unloading: {ev:?}"
        );
        // Touchdown still at the planned time: single support shorter than planned.
        assert!((ev[2].1 - 0.8).abs() < 0.006);
        assert!(m.swing_duration() < 0.4);
        // A foot that never unloads lifts at the cap.
        let mut m = StepMachine::new(timing());
        m.begin_step(Side::Left);
        let ev = run(&mut m, 1.0, |_| 500.0);
        assert!((ev[0].1 - 0.5).abs() < 0.003, "{ev:?}");
    }

    #[test]
    fn an_airborne_swing_foot_starts_the_swing_at_once() {
        let mut m = StepMachine::new(timing());
        assert_eq!(m.airborne(), Event::None, "standing: nothing to start");
        m.begin_step(Side::Left);
        run(&mut m, 0.1, |_| 500.0);
        assert_eq!(m.phase, StepPhase::Shift);
        assert_eq!(m.airborne(), Event::Entered(StepPhase::Swing));
        assert!((m.swing_start_s - m.t_step).abs() < 1e-6);
        // The swing runs from now to the planned touchdown: 0.8 - 0.1 s, longer than planned.
        assert!((m.swing_duration() - 0.7).abs() < 0.003);
        assert_eq!(m.airborne(), Event::None, "already swinging");
        let ev = run(&mut m, 0.8, |t| if t >= 0.8 { 300.0 } else { 0.0 });
        assert_eq!(ev[0].0, StepPhase::Touch);
        assert!((ev[0].1 - 0.8).abs() < 0.006, "touchdown still as planned");
    }

    #[test]
    fn early_contact_triggers_touchdown_but_not_too_early() {
        let mut m = StepMachine::new(timing());
        m.begin_step(Side::Right);
        // Contact reported from 0.5 s (before half the swing) and onwards: touch at half-swing.
        let ev = run(&mut m, 1.0, |t| {
            if t > 0.36 && t < 0.5 {
                0.0
            } else if t >= 0.5 {
                300.0
            } else {
                0.0
            }
        });
        let touch = ev.iter().find(|e| e.0 == StepPhase::Touch).unwrap().1;
        let half = 0.43 + 0.5 * (0.8 - 0.43);
        assert!(touch >= half - 0.003 && touch < 0.8, "touch at {touch}");
    }

    #[test]
    fn load_fraction_ramps_through_the_twilights() {
        let mut m = StepMachine::new(timing());
        m.begin_step(Side::Right);
        assert_eq!(m.load_fraction(), [1.0, 0.5]);
        run(&mut m, 0.2, |_| 500.0);
        let f = m.load_fraction()[1];
        assert!(
            (f - 0.5 * (0.5 + SHIFT_END_FRACTION)).abs() < 0.01,
            "half-way through SHIFT: {f}"
        );
        run(&mut m, 0.215, |_| 0.0);
        assert_eq!(m.phase, StepPhase::Lift);
        let f = m.load_fraction()[1];
        assert!(
            f > 0.2 * SHIFT_END_FRACTION && f < 0.8 * SHIFT_END_FRACTION,
            "half-way through LIFT: {f}"
        );
        run(&mut m, 0.1, |_| 0.0);
        assert_eq!(m.load_fraction(), [1.0, 0.0]);
    }
}
