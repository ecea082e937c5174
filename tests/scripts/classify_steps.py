#!/usr/bin/env python3
"""Why the stepping runs of a push campaign fall: per-run features from the full logs and one
primary failure class per failed run, by explicit numeric rules.

Usage: classify_steps.py OUT SPEC [--host-sim PATH] [--work DIR] [--recovered N] [--seed S]
                         [--no-rerun] [--json FILE]

Written to classify the failures of the controller before the stepping fixes (docs/results/stepping.md):
its trigger box is that controller's, the standing margins (5 cm fore-aft, 9 cm sideways) also while
settling after a step, where the controller now uses settling_margin_x/y_m.

OUT is the `--out` folder of `host-sim campaign SPEC` (its runs.jsonl). Every failed run that took
a step, and a sample of N (default 80) recovered runs that stepped, is re-run alone with
`host-sim campaign SPEC --only-run K --out WORK/run-K` (two processes at a time; WORK defaults to
OUT/classify; an existing WORK/run-K/run.csv is reused) and its run.csv is read. The markdown
report goes to stdout. Standard library only.

Conventions (see the controller: firmware/src/controller/decide.rs, stepping.rs):
  * xi_step = capture - force_est / (95 * 10.323) * 0.675 per axis: the trigger's capture point.
  * xi_true = com + com_v / omega (true COM, omega = sqrt(10.323)): the physical capture point
    (no external force once the push is over).
  * "est" foot = the controller's foot record (left_x/y, right_x/y); "true" = foot_*_x/y/z.
  * A foot's support polygon: its centre +-0.08 m in x, +-0.04 m in y (the COP range, no yaw).
  * Trigger box: both ESTIMATED feet +-(0.08 + 0.05) m in x, +-(0.04 + 0.09) m in y.
  * Unloaded: measured normal force below 40 N. Fall: pelvis_z below 0.8 x its first sample.
"""
import argparse
import csv
import json
import math
import os
import random
import statistics
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

MASS, W2 = 95.0, 10.32278947368421
OMEGA = math.sqrt(W2)
FADE_REST = 0.675  # 1 - omega*tau/(1 + omega*tau), tau = 0.15 s: force_offset_m's fade
UNLOAD_N, CONTACT_N = 40.0, 100.0
HALF = (0.08, 0.04)  # COP half length, half width (m)
BOX = (0.08 + 0.05, 0.04 + 0.09)  # trigger box half extents beyond the feet (m)
CLOSING_WINDOW_S = 1.0
PHASES = ("STAND", "SHIFT", "LIFT", "SWING", "TOUCH")
SIDES = ("left", "right")


# ----------------------------------------------------------------------------------------------
# Geometry


def hull(points):
    """Convex hull (counter-clockwise) of 2-D points (monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def seg_dist(p, a, b):
    ax, ay = b[0] - a[0], b[1] - a[1]
    L = ax * ax + ay * ay
    t = 0.0 if L == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / L))
    return math.hypot(p[0] - a[0] - t * ax, p[1] - a[1] - t * ay)


def signed_dist(p, poly):
    """Distance from p to the convex polygon poly (ccw): negative inside."""
    if any(not math.isfinite(v) for v in p):
        return math.nan
    n = len(poly)
    d = min(seg_dist(p, poly[i], poly[(i + 1) % n]) for i in range(n))
    inside = all(
        (poly[(i + 1) % n][0] - poly[i][0]) * (p[1] - poly[i][1])
        - (poly[(i + 1) % n][1] - poly[i][1]) * (p[0] - poly[i][0])
        >= 0
        for i in range(n)
    )
    return -d if inside else d


def foot_rect(c):
    return [(c[0] + sx * HALF[0], c[1] + sy * HALF[1]) for sx in (-1, 1) for sy in (-1, 1)]


def support(feet):
    """Convex hull of the feet's COP rectangles (feet: list of (x, y) centres)."""
    return hull([p for c in feet for p in foot_rect(c)])


def rect_dist(p, c):
    """Signed distance from p to one foot's rectangle."""
    return signed_dist(p, hull(foot_rect(c)))


def dist(a, b):
    return math.hypot(a[0] - b[0], a[1] - b[1])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def unit(v):
    n = math.hypot(*v)
    return (v[0] / n, v[1] / n) if n > 1e-9 else (math.nan, math.nan)


# ----------------------------------------------------------------------------------------------
# The log


class Log:
    def __init__(self, path):
        with open(path) as f:
            rows = list(csv.reader(f))
        names = [h.split(" ")[0] for h in rows[0]]
        bad = [k for k, r in enumerate(rows[1:], 2) if len(r) != len(names)]
        if bad:
            raise ValueError(
                f"{path}: {len(names)} header names but line {bad[0]} has {len(rows[bad[0] - 1])} "
                "fields (a host-sim whose log columns do not match its header)"
            )
        data = [[float(v) if v not in ("", "NaN", "nan") else math.nan for v in r] for r in rows[1:]]
        self.c = {n: [r[i] for r in data] for i, n in enumerate(names)}
        self.n = len(data)
        self.t = self.c["time"]
        self.dt = self.t[1] - self.t[0]
        self.phase = [int(round(p)) for p in self.c["phase"]]
        self.fz = {"left": self.c["fz_left"], "right": self.c["fz_right"]}

    def v(self, name, i):
        return self.c[name][i]

    def true(self, side, i):
        return (self.c[f"foot_{side}_x"][i], self.c[f"foot_{side}_y"][i])

    def true_z(self, side, i):
        return self.c[f"foot_{side}_z"][i]

    def est(self, side, i):
        return (self.c[f"{side}_x"][i], self.c[f"{side}_y"][i])

    def rec_err(self, side, i):
        return dist(self.est(side, i), self.true(side, i))

    def xi_step(self, i):
        k = FADE_REST / (MASS * W2)
        return (
            self.c["capture_x"][i] - self.c["force_est_x"][i] * k,
            self.c["capture_y"][i] - self.c["force_est_y"][i] * k,
        )

    def xi_true(self, i):
        return (
            self.c["com_x"][i] + self.c["com_vx"][i] / OMEGA,
            self.c["com_y"][i] + self.c["com_vy"][i] / OMEGA,
        )

    def in_box(self, i):
        """Whether xi_step is inside the trigger box over both estimated feet."""
        xs = (self.c["left_x"][i], self.c["right_x"][i])
        ys = (self.c["left_y"][i], self.c["right_y"][i])
        p = self.xi_step(i)
        return (
            min(xs) - BOX[0] <= p[0] <= max(xs) + BOX[0]
            and min(ys) - BOX[1] <= p[1] <= max(ys) + BOX[1]
        )

    def box_excess(self, i):
        """How far xi_step is beyond the trigger box (max over axes; negative: inside)."""
        xs = (self.c["left_x"][i], self.c["right_x"][i])
        ys = (self.c["left_y"][i], self.c["right_y"][i])
        p = self.xi_step(i)
        ex = max(min(xs) - BOX[0] - p[0], p[0] - max(xs) - BOX[0])
        ey = max(min(ys) - BOX[1] - p[1], p[1] - max(ys) - BOX[1])
        return max(ex, ey)


def other(side):
    return "right" if side == "left" else "left"


def steps_of(log):
    """The steps: from each entry into SHIFT (from STAND, or straight from TOUCH when the
    closing step begins in the tick the first one ends) to the next STAND or SHIFT entry, with
    their phase-entry indices ("end": the first index after the step; None at the log's end)."""
    starts = [
        i for i in range(log.n) if log.phase[i] == 1 and (i == 0 or log.phase[i - 1] != 1)
    ]
    out = []
    for a in starts:
        s = {"shift": a}
        j = a
        while j < log.n and log.phase[j] != 0 and (j == a or not (log.phase[j] == 1 and log.phase[j - 1] != 1)):
            s.setdefault(PHASES[log.phase[j]].lower(), j)
            j += 1
        s["end"] = j if j < log.n else None
        out.append(s)
    return out


def swing_side(log, s):
    """The stepping foot: the one that rose the most during SWING (else during the block)."""
    a = s.get("swing", s["shift"])
    b = s.get("touch") or s.get("end") or log.n
    b = max(b, a + 1)
    rise = {
        side: max(log.true_z(side, i) for i in range(a, b)) - log.true_z(side, s["shift"])
        for side in SIDES
    }
    return max(SIDES, key=lambda k: rise[k])


def unloaded_stats(log, side, a, b, phase0=True):
    """Seconds `side` was unloaded in [a, b) (only STAND ticks if phase0) and its true travel."""
    t, path = 0.0, 0.0
    for i in range(a, b):
        if phase0 and log.phase[i] != 0:
            continue
        if log.fz[side][i] < UNLOAD_N:
            t += log.dt
            if i + 1 < log.n:
                path += dist(log.true(side, i + 1), log.true(side, i))
    return t, path


# ----------------------------------------------------------------------------------------------
# Features


def longest_unloaded(log, side, a, b):
    """Longest continuous run (s) of `side` below UNLOAD_N in [a, b), and where it starts."""
    best, start, run0 = 0, None, None
    for i in range(a, b):
        if log.fz[side][i] < UNLOAD_N:
            if run0 is None:
                run0 = i
            if i - run0 + 1 > best:
                best, start = i - run0 + 1, run0
        else:
            run0 = None
    return best * log.dt, start


def features(log, params):
    f = {}
    h = params["heading_deg"]
    f["heading"] = h
    f["impulse"] = params["impulse_ns"]
    f["duration"] = params["duration_s"]
    f["friction"] = params.get("friction", math.nan)
    u_push = (math.cos(math.radians(h)), math.sin(math.radians(h)))
    f["downwind"] = "left" if u_push[1] > 0 else "right"
    # Lateral enough for "downwind" to mean something: outside the 0 and 180 sectors.
    f["lateral"] = abs(u_push[1]) > math.sin(math.radians(22.5))
    push = [i for i in range(log.n) if log.v("push_x", i) != 0 or log.v("push_y", i) != 0]
    i_push = push[0] if push else 0
    i_push_end = push[-1] if push else 0
    f["t_push"] = log.t[i_push]
    z0 = log.v("pelvis_z", 0)
    fall = next((i for i in range(log.n) if log.v("pelvis_z", i) < 0.8 * z0), None)
    f["fell"] = fall is not None
    f["t_fall"] = log.t[fall] - f["t_push"] if fall is not None else math.nan
    steps = [s for s in steps_of(log) if s["shift"] >= i_push]
    # Only the steps that begin before the fall count (a "step" of a robot on the ground is not
    # one).
    if fall is not None:
        steps = [s for s in steps if s["shift"] < fall]
    f["n_steps"] = len(steps)
    f["n_touch"] = sum(1 for s in steps if "touch" in s)
    if not steps:
        return f
    s1 = steps[0]
    f["trigger_delay"] = log.t[s1["shift"]] - f["t_push"]
    f["push_over_at_shift"] = s1["shift"] > i_push_end
    # Before the first step: unloaded time, slide, lift and record error per foot while STANDing.
    for side in SIDES:
        tu, _ = unloaded_stats(log, side, i_push, s1["shift"])
        f[f"pre_unloaded_{side}"] = tu
        f[f"pre_slide_{side}"] = dist(log.true(side, s1["shift"]), log.true(side, i_push))
        f[f"pre_lift_{side}"] = max(
            log.true_z(side, i) - log.true_z(other(side), i) for i in range(i_push, s1["shift"] + 1)
        )
        f[f"pre_rec_err_{side}"] = log.rec_err(side, s1["shift"])
    f["pre_unloaded_max"] = max(f["pre_unloaded_left"], f["pre_unloaded_right"])
    f["xi_box_excess_at_shift1"] = log.box_excess(s1["shift"])
    sw1 = swing_side(log, s1)
    st1 = other(sw1)
    f["swing1"] = sw1
    f["swing1_downwind"] = sw1 == f["downwind"]
    for k in ("unloaded", "slide", "rec_err", "lift"):
        f[f"pre_{k}_swing"] = f[f"pre_{k}_{sw1}"]
        f[f"pre_{k}_stance"] = f[f"pre_{k}_{st1}"]
    f.update(step_features(log, s1, sw1, "s1", u_push))
    # The second step.
    if len(steps) >= 2:
        s2 = steps[1]
        sw2 = swing_side(log, s2)
        st2 = other(sw2)
        f["swing2"] = sw2
        f["swing2_same_foot"] = sw2 == sw1
        k = s2["shift"]
        end1 = s1.get("end")
        f["s2_since_touch1"] = log.t[k] - log.t[end1] if end1 is not None else math.nan
        f["s2_box_excess"] = log.box_excess(k)
        if f["s2_box_excess"] > 0:
            f["s2_reason"] = "capture"
        elif f["s2_since_touch1"] <= CLOSING_WINDOW_S + 0.01:
            f["s2_reason"] = "lift"
        else:
            f["s2_reason"] = "unknown"
        f["s2_xi_to_stance_est"] = dist(log.xi_step(k), log.est(st2, k))
        f["s2_xi_to_stance_true"] = dist(log.xi_true(k), log.true(st2, k))
        f["s2_xi_true_stance_rect"] = rect_dist(log.xi_true(k), log.true(st2, k))
        a = end1 if end1 is not None else k
        tu, _ = unloaded_stats(log, sw2, a, k + 1)
        f["s2_pre_unloaded"] = tu
        f["s2_pre_lift"] = max(log.true_z(sw2, i) - log.true_z(st2, i) for i in range(a, k + 1))
        f["s2_pre_slide"] = dist(log.true(sw2, k), log.true(sw2, a))
        f.update(step_features(log, s2, sw2, "s2", u_push))
    # After the last step: the final support, and the capture point in it.
    last = steps[-1]
    e = last.get("end")
    if e is not None:
        lf, rf = log.true("left", e), log.true("right", e)
        f["final_gap_x"] = lf[0] - rf[0]
        f["final_gap_y"] = lf[1] - rf[1]
        gx, gy = abs(f["final_gap_x"]), f["final_gap_y"]
        # The stance the steps left (nominal: gap_y 0.20, gap_x 0).
        f["final_stance"] = (
            "crossed/narrow" if gy < 0.12 else
            "wide+diagonal" if gy > 0.35 and gx > 0.2 else
            "wide" if gy > 0.35 else
            "diagonal" if gx > 0.2 else
            "sensible"
        )
        f["final_xi_true_hull"] = signed_dist(log.xi_true(e), support([lf, rf]))
        f["final_xi_step_hull_est"] = signed_dist(
            log.xi_step(e), support([log.est("left", e), log.est("right", e)])
        )
        # Standing after the last step, until the fall (or the log's end): the longest time one
        # foot carried nothing, how high that foot rose above the other while the pelvis was
        # still up (>= 0.9 x start), and how far it moved.
        b = fall if fall is not None else log.n
        b = max(b, e + 1)
        best = (0.0, None, None)
        for side in SIDES:
            t_un, i0 = longest_unloaded(log, side, e, b)
            if t_un > best[0]:
                best = (t_un, i0, side)
        f["post_one_foot_s"] = best[0]
        f["post_one_foot_side"] = best[2]
        # Whether the foot that unloaded is the one the last step put down (else: the robot
        # ended up standing on the foot that just landed).
        f["post_unloaded_is_last_swing"] = (
            best[2] == swing_side(log, last) if best[2] is not None else None
        )
        # "Up": pelvis above 0.9 x start and tilted less than 0.35 rad (20 deg) in roll and pitch
        # (the recovered runs stay below 0.16 rad), so the toppling itself is not counted.
        tilt = lambda i: max(abs(log.v("pelvis_roll", i)), abs(log.v("pelvis_pitch", i)))
        up = [i for i in range(e, b) if log.v("pelvis_z", i) >= 0.9 * z0 and tilt(i) < 0.35]
        f["post_up_s"] = len(up) * log.dt
        if best[2] is not None and up:
            side = best[2]
            f["post_lift_m"] = max(log.true_z(side, i) - log.true_z(other(side), i) for i in up)
        else:
            f["post_lift_m"] = 0.0
        # Tilt reached while standing after the last step, before the fall.
        f["post_tilt_rad"] = max(tilt(i) for i in range(e, b))
        # How long the robot stood up after the last step before it tilted past 0.35 rad.
        tip = next((i for i in range(e, b) if tilt(i) >= 0.35), None)
        f["post_tip_s"] = log.t[tip] - log.t[e] if tip is not None else math.nan
        f["post_stand_s"] = log.t[b - 1] - log.t[e]
        f["last_end_to_fall"] = log.t[fall] - log.t[e] if fall is not None else math.nan
    # The end of the log: the campaign's rest test is the COM slower than 5 cm/s over the last
    # 0.5 s; how wrong the foot records and the COM estimate are.
    w = int(round(0.5 / log.dt))
    a, b = log.n - 1 - w, log.n - 1
    f["end_max_com_v"] = max(
        math.hypot(log.v("com_vx", i), log.v("com_vy", i)) for i in range(a, b + 1)
    )
    w2 = int(round(1.0 / log.dt))
    xs = [log.v("com_x", i) for i in range(log.n - 1 - w2, log.n)]
    ys = [log.v("com_y", i) for i in range(log.n - 1 - w2, log.n)]
    f["end_sway_m"] = math.hypot(max(xs) - min(xs), max(ys) - min(ys))
    xs0 = [log.v("com_x", i) for i in range(log.n - 1 - 2 * w2, log.n - 1 - w2)]
    ys0 = [log.v("com_y", i) for i in range(log.n - 1 - 2 * w2, log.n - 1 - w2)]
    prev = math.hypot(max(xs0) - min(xs0), max(ys0) - min(ys0))
    # Sway growth: last second's extent over the second before (< 1: decaying).
    f["end_sway_ratio"] = f["end_sway_m"] / prev if prev > 0 else math.nan
    # Sway period from the mean-crossings of the COM along its main sway axis, last 2 s.
    xs2 = [log.v("com_x", i) for i in range(log.n - 1 - 2 * w2, log.n)]
    ys2 = [log.v("com_y", i) for i in range(log.n - 1 - 2 * w2, log.n)]
    axis = xs2 if max(xs2) - min(xs2) >= max(ys2) - min(ys2) else ys2
    m = statistics.fmean(axis)
    cross = [i for i in range(1, len(axis)) if (axis[i - 1] - m) * (axis[i] - m) < 0]
    f["end_sway_period_s"] = (
        2 * (cross[-1] - cross[0]) * log.dt / (len(cross) - 1) if len(cross) >= 3 else math.nan
    )
    f["end_rec_err"] = max(log.rec_err(side, b) for side in SIDES)
    f["end_com_err"] = dist(
        (log.v("com_est_x", b), log.v("com_est_y", b)), (log.v("com_x", b), log.v("com_y", b))
    )
    # The fall and the 0.5 s before it.
    if fall is not None:
        a = max(0, fall - w)
        for side in SIDES:
            f[f"fall_unloaded_{side}"] = sum(
                log.dt for i in range(a, fall) if log.fz[side][i] < UNLOAD_N
            )
            f[f"fall_slide_{side}"] = dist(log.true(side, fall), log.true(side, a))
            f[f"fall_rec_err_{side}"] = log.rec_err(side, a)
        # The foot that carried nothing for most of the window, its share of it and its slide.
        side = max(SIDES, key=lambda s: f[f"fall_unloaded_{s}"])
        f["fall_unloaded_side"] = side
        f["fall_unloaded_s"] = f[f"fall_unloaded_{side}"]
        f["fall_unloaded_slide"] = f[f"fall_slide_{side}"]
        f["fall_loaded_slide"] = f[f"fall_slide_{other(side)}"]
        f["fall_rec_err"] = max(f["fall_rec_err_left"], f["fall_rec_err_right"])
        f["fall_phase_active"] = any(log.phase[i] != 0 for i in range(a, fall))
        c0 = (log.v("com_x", a), log.v("com_y", a))
        c1 = (log.v("com_x", fall), log.v("com_y", fall))
        f["fall_com_drift"] = dist(c1, c0)
        f["fall_xi_true_hull_start"] = signed_dist(
            log.xi_true(a), support([log.true("left", a), log.true("right", a)])
        )
        # Direction of the fall relative to the push: +1 the way the push drove, -1 back.
        d = unit(sub(c1, c0))
        f["fall_dir_vs_push"] = dot(d, u_push) if math.isfinite(d[0]) else math.nan
    f["viso_up"] = math.nan
    return f


def step_features(log, s, sw, tag, u_push):
    """Features of one step `s` with swing foot `sw`, keys prefixed with `tag`."""
    f = {}
    st = other(sw)
    f[f"{tag}_touched"] = "touch" in s
    f[f"{tag}_shift_s"] = log.t[s["lift"]] - log.t[s["shift"]] if "lift" in s else math.nan
    if "swing" not in s:
        return f
    lo = s["swing"]
    # A stale start: the swing foot's record against where it truly is at lift-off.
    f[f"{tag}_start_stale"] = log.rec_err(sw, lo)
    f[f"{tag}_stance_stale"] = log.rec_err(st, lo)
    if "touch" not in s:
        return f
    td = s["touch"]
    f[f"{tag}_swing_s"] = log.t[td] - log.t[lo]
    f[f"{tag}_tilt_td"] = max(abs(log.v("pelvis_roll", td)), abs(log.v("pelvis_pitch", td)))
    f[f"{tag}_foot_z_td"] = log.true_z(sw, td) - log.true_z(st, td)
    target = (log.v("footstep_x", td - 1), log.v("footstep_y", td - 1))
    # The planned step against the stance foot's record (the planner's reach box is relative to
    # it: |dx| <= 0.55 m, 0.12 <= |dy| <= 0.5 m).
    f[f"{tag}_plan_dx"] = target[0] - log.est(st, lo)[0]
    f[f"{tag}_plan_dy"] = target[1] - log.est(st, lo)[1]
    f[f"{tag}_at_reach"] = abs(f[f"{tag}_plan_dy"]) >= 0.49 or abs(f[f"{tag}_plan_dx"]) >= 0.54
    u = unit(sub(target, log.est(sw, lo)))
    if not math.isfinite(u[0]) or dist(target, log.est(sw, lo)) < 0.03:
        u = u_push
    n = (-u[1], u[0])
    e = s.get("end") if s.get("end") is not None else td
    land = log.true(sw, td)
    stance = log.true(st, e)
    # The true landing against the plan's footstep (a world-frame comparison; the footstep is
    # in the estimator's frame, which agrees with the true one as far as the stance foot's
    # record does: `stance_stale`).
    err = sub(land, target)
    f[f"{tag}_land_along"] = dot(err, u)
    f[f"{tag}_land_across"] = dot(err, n)
    f[f"{tag}_land_err"] = math.hypot(*err)
    f[f"{tag}_step_len_plan"] = dist(target, log.est(sw, lo))
    f[f"{tag}_step_len_true"] = dist(land, log.true(sw, lo))
    f[f"{tag}_slide_after_td"] = dist(log.true(sw, e), log.true(sw, td))
    rel = sub(log.true(sw, e), stance)
    f[f"{tag}_rel_x"] = rel[0]
    f[f"{tag}_rel_y"] = rel[1]
    hull_t = support([log.true(sw, e), stance])
    xi_t = log.xi_true(e)
    f[f"{tag}_xi_true_hull"] = signed_dist(xi_t, hull_t)
    f[f"{tag}_xi_true_to_stance"] = dist(xi_t, stance)
    f[f"{tag}_xi_true_beyond_landed"] = rect_dist(xi_t, log.true(sw, e))
    xi_s = log.xi_step(e)
    hull_e = support([log.est(sw, e), log.est(st, e)])
    f[f"{tag}_xi_step_hull_est"] = signed_dist(xi_s, hull_e)
    f[f"{tag}_xi_step_to_stance_est"] = dist(xi_s, log.est(st, e))
    f[f"{tag}_rec_err_{sw}"] = log.rec_err(sw, e)
    f[f"{tag}_rec_err_{st}"] = log.rec_err(st, e)
    f[f"{tag}_rec_err_max"] = max(log.rec_err(sw, e), log.rec_err(st, e))
    return f


# ----------------------------------------------------------------------------------------------
# Classes

# Thresholds (m, s). Each is checked against the recovered sample in the report.
LATE_S = 0.30  # first SHIFT later than this after the push starts ...
ONE_FOOT_S = 0.25  # ... after one foot carried < 40 N for at least this long while STANDing
NOT_CAUGHT_M = 0.05  # xi_true this far outside both true feet after the first touchdown
NARROW_M = 0.15  # final |left_y - right_y| below this: feet side by side

CLASSES = [
    ("NOT_AT_REST", "did not fall (pelvis stayed above 80 %) but the COM still moved faster than "
     "5 cm/s in the last 0.5 s"),
    ("LATE_TRIGGER_ONE_FOOT", f"first SHIFT > {LATE_S} s after the push starts, and one foot was "
     f"unloaded (< 40 N) >= {ONE_FOOT_S} s while STANDing before it"),
    ("FIRST_STEP_NOT_CAUGHT", f"after the first touchdown (end of TOUCH) xi_true is > {NOT_CAUGHT_M} m "
     "outside the convex hull of both true feet, or outside it at all when the footstep was planned "
     "at the planner's reach bound (it could not have gone further)"),
    ("CAPTURE_SECOND_STEP", "first step caught xi_true (within 5 cm of the hull) but the second step "
     "fired because xi_step was outside the trigger box"),
    ("CLOSING_STEP_NARROW", f"the second step was the closing step (xi_step inside the box, < 1 s "
     f"after the touchdown) and it ended with the feet side by side, |gap_y| < {NARROW_M} m"),
    ("CLOSING_STEP_WIDE", f"the closing step as above, ending with |gap_y| >= {NARROW_M} m (a wide "
     "or diagonal stance)"),
    ("OTHER", "none of the above"),
]


def classify(f):
    """(class, sub-tag) of a failed run, by the first rule that holds."""
    g = lambda k: f.get(k, math.nan) if f.get(k) is not None else math.nan
    if not f["fell"]:
        sub_ = "one foot unloaded > 0.3 s" if g("post_one_foot_s") > 0.3 else "sway, feet down"
        return "NOT_AT_REST", sub_
    if f["n_steps"] == 0:
        return "OTHER", "no step before the fall"
    if g("trigger_delay") > LATE_S and g("pre_unloaded_max") >= ONE_FOOT_S:
        side = "swing foot" if g("pre_unloaded_swing") >= g("pre_unloaded_stance") else "stance foot"
        return "LATE_TRIGGER_ONE_FOOT", f"{side} unloaded"
    if g("s1_xi_true_hull") > NOT_CAUGHT_M or (f.get("s1_at_reach") and g("s1_xi_true_hull") > 0):
        if f.get("s1_at_reach"):
            return "FIRST_STEP_NOT_CAUGHT", "plan at the reach bound"
        if g("s1_land_err") > 0.10:
            return "FIRST_STEP_NOT_CAUGHT", "landing error > 0.1 m"
        return "FIRST_STEP_NOT_CAUGHT", "inside reach"
    if f["n_steps"] < 2:
        return "OTHER", "one step, caught, then fell"
    if f.get("s2_reason") == "capture":
        return "CAPTURE_SECOND_STEP", ("immediate" if g("s2_since_touch1") < 0.1 else "late")
    if f.get("s2_reason") == "lift":
        if abs(g("final_gap_y")) < NARROW_M:
            return "CLOSING_STEP_NARROW", ""
        sub_ = "one foot lifted" if g("post_lift_m") > 0.05 else "feet down"
        return "CLOSING_STEP_WIDE", sub_
    return "OTHER", f"second step: {f.get('s2_reason')}"


# ----------------------------------------------------------------------------------------------
# Report


def sector(h):
    c = int(round(h / 45.0)) % 8
    return [0, 45, 90, 135, 180, -135, -90, -45][c]


SECTORS = [0, 45, 90, 135, 180, -135, -90, -45]


def finite(vals):
    return [v for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]


def pct(v, q):
    v = sorted(v)
    if not v:
        return math.nan
    i = q * (len(v) - 1)
    lo, hi = math.floor(i), math.ceil(i)
    return v[lo] + (v[hi] - v[lo]) * (i - lo)


def summ(vals, unit=""):
    v = finite(vals)
    if not v:
        return "–"
    return f"{statistics.median(v):.3g} [{min(v):.3g}, {max(v):.3g}] (n={len(v)})"


def summ_rec(vals):
    v = finite(vals)
    if not v:
        return "–"
    return f"{statistics.median(v):.3g} [p90 {pct(v, 0.9):.3g}, max {max(v):.3g}] (n={len(v)})"


def frac(rows, key):
    v = [r.get(key) for r in rows if r.get(key) is not None]
    if not v:
        return "–"
    return f"{sum(1 for x in v if x)}/{len(v)}"


# The evidence per class: (feature, label).
EVIDENCE = {
    "NOT_AT_REST": [
        ("end_max_com_v", "max COM speed, last 0.5 s (m/s)"),
        ("end_sway_m", "COM sway, last 1 s (m, extent)"),
        ("end_sway_ratio", "sway extent last 1 s / the 1 s before"),
        ("end_sway_period_s", "sway period, last 2 s (s)"),
        ("end_rec_err", "worst foot-record error at the end (m)"),
        ("end_com_err", "COM estimate error at the end (m)"),
        ("final_xi_true_hull", "xi_true vs final hull after the last step (m, <0 inside)"),
        ("final_gap_x", "final left−right x (m)"),
        ("final_gap_y", "final left−right y (m)"),
        ("post_one_foot_s", "longest one-foot (<40 N) time after the last step (s)"),
    ],
    "LATE_TRIGGER_ONE_FOOT": [
        ("trigger_delay", "push start → first SHIFT (s)"),
        ("pre_unloaded_max", "longest-unloaded foot's unloaded time before the step (s)"),
        ("pre_unloaded_swing", "… of the foot that then swung (s)"),
        ("pre_unloaded_stance", "… of the foot that then stood (s)"),
        ("pre_slide_swing", "true slide of the swing foot before the step (m)"),
        ("pre_slide_stance", "true slide of the stance foot before the step (m)"),
        ("s1_start_stale", "swing foot |est − true| at lift-off (m)"),
        ("s1_land_err", "first landing vs planned footstep (m)"),
        ("s1_xi_true_hull", "xi_true vs hull after the first touchdown (m)"),
        ("t_fall", "push start → fall (s)"),
    ],
    "FIRST_STEP_NOT_CAUGHT": [
        ("trigger_delay", "push start → first SHIFT (s)"),
        ("s1_plan_dx", "planned footstep − stance record, x (m)"),
        ("s1_plan_dy", "planned footstep − stance record, y (m)"),
        ("s1_land_along", "landing − footstep along the step (m, + beyond)"),
        ("s1_land_across", "landing − footstep across the step (m)"),
        ("s1_xi_true_hull", "xi_true outside the hull after the first touchdown (m)"),
        ("s1_xi_true_beyond_landed", "xi_true vs the landed foot's own rectangle (m)"),
        ("s1_xi_step_hull_est", "xi_step vs the estimated hull (m)"),
        ("s2_since_touch1", "first touchdown end → second SHIFT (s)"),
        ("t_fall", "push start → fall (s)"),
    ],
    "CAPTURE_SECOND_STEP": [
        ("s1_xi_true_hull", "xi_true vs hull after the first touchdown (m)"),
        ("s1_xi_step_hull_est", "xi_step vs estimated hull after the first touchdown (m)"),
        ("s2_since_touch1", "first touchdown end → second SHIFT (s)"),
        ("s2_box_excess", "xi_step beyond the trigger box at the second SHIFT (m)"),
        ("s2_xi_to_stance_est", "xi_step → stance record at the second SHIFT (m)"),
        ("s2_plan_dx", "second footstep − stance record, x (m)"),
        ("s2_plan_dy", "second footstep − stance record, y (m)"),
        ("s2_swing_s", "second swing duration (s)"),
        ("s2_land_along", "second landing − footstep along the step (m)"),
        ("s2_land_err", "second landing vs its footstep (m)"),
        ("s2_tilt_td", "pelvis |roll|/|pitch| max at the second touchdown (rad)"),
        ("s2_foot_z_td", "swing foot height above the stance foot at touchdown (m)"),
        ("final_xi_true_hull", "xi_true vs final hull (m)"),
        ("final_gap_x", "final left−right x (m)"),
        ("final_gap_y", "final left−right y (m)"),
        ("last_end_to_fall", "last step end → fall (s)"),
    ],
    "CLOSING_STEP_NARROW": [
        ("s1_xi_true_hull", "xi_true vs hull after the first touchdown (m)"),
        ("s2_since_touch1", "first touchdown end → closing SHIFT (s)"),
        ("s2_pre_unloaded", "closing foot unloaded before its SHIFT (s)"),
        ("s2_xi_to_stance_true", "xi_true → stance foot at the closing SHIFT (m)"),
        ("s2_step_len_plan", "closing step planned length (m)"),
        ("s2_plan_dx", "closing footstep − stance record, x (m)"),
        ("s2_plan_dy", "closing footstep − stance record, y (m)"),
        ("s2_start_stale", "closing foot |est − true| at lift-off (m)"),
        ("final_gap_x", "final left−right x (m)"),
        ("final_gap_y", "final left−right y (m)"),
        ("final_xi_true_hull", "xi_true vs final hull (m)"),
        ("last_end_to_fall", "closing step end → fall (s)"),
    ],
    "CLOSING_STEP_WIDE": [
        ("s1_xi_true_hull", "xi_true vs hull after the first touchdown (m)"),
        ("s2_since_touch1", "first touchdown end → closing SHIFT (s)"),
        ("s2_pre_unloaded", "closing foot unloaded before its SHIFT (s)"),
        ("s2_pre_slide", "closing foot true slide before its SHIFT (m)"),
        ("s2_xi_to_stance_true", "xi_true → stance foot at the closing SHIFT (m)"),
        ("s2_step_len_plan", "closing step planned length (m)"),
        ("s2_plan_dx", "closing footstep − stance record, x (m)"),
        ("s2_plan_dy", "closing footstep − stance record, y (m)"),
        ("s2_start_stale", "closing foot |est − true| at lift-off (m)"),
        ("s2_rec_err_max", "worst foot-record error at the closing touchdown (m)"),
        ("final_gap_x", "final left−right x (m)"),
        ("final_gap_y", "final left−right y (m)"),
        ("final_xi_true_hull", "xi_true vs final hull (m)"),
        ("post_one_foot_s", "longest one-foot time after the closing step (s)"),
        ("post_lift_m", "that foot's height above the other while up (m)"),
        ("post_tip_s", "closing step end → pelvis tilt 0.35 rad (s)"),
        ("last_end_to_fall", "closing step end → fall (s)"),
    ],
    "OTHER": [
        ("trigger_delay", "push start → first SHIFT (s)"),
        ("s1_xi_true_hull", "xi_true vs hull after the first touchdown (m)"),
        ("final_xi_true_hull", "xi_true vs final hull (m)"),
    ],
}

# Features compared between failed (per class) and recovered runs.
COMPARE = [
    ("trigger_delay", "push start → first SHIFT (s)"),
    ("pre_unloaded_max", "longest pre-step unloaded time, either foot (s)"),
    ("pre_slide_swing", "pre-step true slide, swing foot (m)"),
    ("pre_slide_stance", "pre-step true slide, stance foot (m)"),
    ("s1_start_stale", "first swing foot |est − true| at lift-off (m)"),
    ("s1_swing_s", "first swing duration (s)"),
    ("s1_step_len_plan", "first step planned length (m)"),
    ("s1_plan_dy", "first footstep − stance record, |y| (m)"),
    ("s1_land_along", "first landing − footstep, along (m)"),
    ("s1_land_across", "first landing − footstep, across (m)"),
    ("s1_xi_true_hull", "xi_true vs hull, first touchdown (m)"),
    ("s1_xi_true_to_stance", "xi_true → stance foot, first touchdown (m)"),
    ("s1_xi_step_hull_est", "xi_step vs estimated hull, first touchdown (m)"),
    ("s1_rec_err_max", "worst foot-record error, first touchdown (m)"),
    ("s2_since_touch1", "first touchdown end → second SHIFT (s)"),
    ("s2_box_excess", "xi_step beyond the trigger box at the second SHIFT (m)"),
    ("s2_xi_to_stance_true", "xi_true → stance foot at the second SHIFT (m)"),
    ("s2_xi_to_stance_est", "xi_step → stance record at the second SHIFT (m)"),
    ("s2_pre_unloaded", "second swing foot unloaded before its SHIFT (s)"),
    ("s2_pre_slide", "second swing foot true slide before its SHIFT (m)"),
    ("s2_start_stale", "second swing foot |est − true| at lift-off (m)"),
    ("s2_step_len_plan", "second step planned length (m)"),
    ("s2_swing_s", "second swing duration (s)"),
    ("s2_land_along", "second landing − footstep, along (m)"),
    ("s2_land_err", "second landing vs footstep (m)"),
    ("s2_tilt_td", "pelvis tilt at the second touchdown (rad)"),
    ("s2_foot_z_td", "second swing foot height above the stance foot at touchdown (m)"),
    ("s2_rec_err_max", "worst foot-record error, second touchdown (m)"),
    ("final_gap_x", "final left−right x (m)"),
    ("final_gap_y", "final left−right y (m)"),
    ("final_xi_true_hull", "xi_true vs final hull (m)"),
    ("final_xi_step_hull_est", "xi_step vs final estimated hull (m)"),
    ("post_one_foot_s", "longest one-foot time after the last step (s)"),
    ("post_lift_m", "one-foot lift above the other foot, pelvis up (m)"),
    ("post_tip_s", "last step end → pelvis tilt 0.35 rad (s)"),
    ("end_com_err", "COM estimate error at the end (m)"),
    ("end_sway_m", "COM sway extent, last 1 s (m)"),
    ("end_sway_ratio", "sway extent last 1 s / the 1 s before"),
    ("end_max_com_v", "max COM speed, last 0.5 s (m/s)"),
    ("end_rec_err", "worst foot-record error at the end (m)"),
]


def fmt(v, nd=3):
    if isinstance(v, bool):
        return "y" if v else "n"
    if isinstance(v, (int, float)):
        return "–" if not math.isfinite(v) else f"{v:.{nd}f}"
    return "–" if v is None else str(v)


def report(out, spec, runs, feats, failed_ids, rec_ids, mismatch, host_sim="host-sim"):
    P = print
    stepped = [r for r in runs if r["outcome"]["steps"] > 0]
    P(f"# Why the stepping runs fall: `{spec}` on `{out}`\n")
    P(f"{len(runs)} runs; {len(stepped)} took a step; {len(failed_ids)} of them did not recover. "
      f"Re-ran all {len(failed_ids)} failed stepping runs and {len(rec_ids)} recovered stepping runs "
      f"(random sample, for comparison) alone with `{host_sim} campaign {spec} --only-run K`. "
      + ("Every re-run reproduced its campaign outcome (recovered, steps)." if not mismatch
         else f"**Re-runs that did not reproduce their outcome: {mismatch}.**"))
    P()
    P("Conventions: xi_step = capture − force_est/(95·10.323)·0.675 (the trigger's capture point); "
      "xi_true = true COM + true COM velocity/ω (ω² = 10.323); hull = convex hull of both TRUE feet's "
      "COP rectangles (±0.08 m × ±0.04 m, no yaw), signed distance (negative inside); 'est' = the "
      "controller's foot record (left/right_x/y), 'true' = foot_*_x/y/z; unloaded = < 40 N; "
      "fall = pelvis_z < 0.8 × its first sample (times below are from the push start unless said). "
      "A step's end is its first tick back in STAND (or the tick the next SHIFT begins); "
      "only steps that begin before the fall are counted. Left−right gaps are true foot "
      "positions (nominal stance: gap_x 0, gap_y +0.20).\n")
    P("## Class rules (first that holds)\n")
    for i, (c, d) in enumerate(CLASSES, 1):
        P(f"{i}. **{c}**: {d}.")
    P("\nSub-tags: FIRST_STEP_NOT_CAUGHT 'plan at the reach bound' = planned footstep |dy| ≥ 0.49 m or "
      "|dx| ≥ 0.54 m from the stance record (planner box: |dx| ≤ 0.55, |dy| ≤ 0.5); else 'landing "
      "error > 0.1 m'; else 'inside reach'. CAPTURE_SECOND_STEP 'immediate' < 0.1 s after the first "
      "touchdown ended. CLOSING_STEP_WIDE 'one foot lifted' = after the closing step one foot rose "
      "> 5 cm above the other while the robot was still up (pelvis ≥ 0.9 × start, roll and pitch "
      "< 0.35 rad). NOT_AT_REST 'one foot unloaded' = after the last step one foot carried < 40 N "
      "for > 0.3 s in one stretch.\n")
    P("Thresholds are judgement calls checked against the recovered sample (next sections): "
      f"late trigger {LATE_S} s (recovered: see `trigger_delay`), one foot {ONE_FOOT_S} s "
      f"(recovered max of `pre_unloaded_max`), not caught {NOT_CAUGHT_M} m (recovered max of "
      f"`s1_xi_true_hull`), narrow {NARROW_M} m.\n")

    cls = {k: feats[k]["class"] for k in failed_ids}
    P("## Counts per class and heading sector\n")
    P("Sector = heading rounded to the nearest 45° (0: push drives the robot forward +x, 90: toward "
      "its left +y).\n")
    hdr = "| class | total | " + " | ".join(f"{s}°" for s in SECTORS) + " |"
    P(hdr)
    P("|" + "---|" * (len(SECTORS) + 2))
    for c, _ in CLASSES:
        ks = [k for k in failed_ids if cls[k] == c]
        if not ks:
            continue
        row = [sum(1 for k in ks if sector(feats[k]["heading"]) == s) for s in SECTORS]
        P(f"| {c} | {len(ks)} | " + " | ".join(str(x) for x in row) + " |")
    row = [sum(1 for k in failed_ids if sector(feats[k]["heading"]) == s) for s in SECTORS]
    P(f"| all failed stepping runs | {len(failed_ids)} | " + " | ".join(str(x) for x in row) + " |")
    row = [sum(1 for r in stepped if sector(r["params"]["heading_deg"]) == s) for s in SECTORS]
    P(f"| stepping runs (campaign) | {len(stepped)} | " + " | ".join(str(x) for x in row) + " |")
    row = [sum(1 for r in runs if sector(r["params"]["heading_deg"]) == s) for s in SECTORS]
    P(f"| all runs (campaign) | {len(runs)} | " + " | ".join(str(x) for x in row) + " |")
    P()
    P("Sub-tags:\n")
    for c, _ in CLASSES:
        ks = [k for k in failed_ids if cls[k] == c]
        tags = {}
        for k in ks:
            tags.setdefault(feats[k]["subclass"], []).append(k)
        if ks:
            P(f"- {c}: " + "; ".join(f"{t or '—'} {len(v)}" for t, v in sorted(tags.items(), key=lambda x: -len(x[1]))))
    P()

    P("## Evidence per class\n")
    P("median [min, max] (n) over the class's runs.\n")
    for c, desc in CLASSES:
        ks = [k for k in failed_ids if cls[k] == c]
        if not ks:
            continue
        rows = [feats[k] for k in ks]
        P(f"### {c} ({len(ks)} runs)\n")
        P(f"{desc}.\n")
        P(f"- impulse {summ([r['impulse'] for r in rows])} N·s, duration {summ([r['duration'] for r in rows])} s")
        P(f"- first swing foot downwind: {frac(rows, 'swing1_downwind')} (lateral pushes only: "
          f"{frac([r for r in rows if r['lateral']], 'swing1_downwind')})")
        P("- final stance (true feet after the last step; sensible = 0.12 ≤ gap_y ≤ 0.35 m and "
          "|gap_x| ≤ 0.2 m): " + ", ".join(
            f"{t} {sum(1 for r in rows if r.get('final_stance') == t)}"
            for t in ("sensible", "wide", "diagonal", "wide+diagonal", "crossed/narrow")))
        P(f"- second step fired by: " + ", ".join(
            f"{t} {sum(1 for r in rows if r.get('s2_reason') == t)}" for t in ("capture", "lift", "unknown"))
          + f", none {sum(1 for r in rows if r.get('s2_reason') is None)}")
        fr = [r for r in rows if r["fell"]]
        if fr:
            P(f"- fell: {len(fr)}; 0.5 s before the fall: the mostly-unloaded foot carried < 40 N for "
              f"{summ([r.get('fall_unloaded_s') for r in fr])} s and slid {summ([r.get('fall_unloaded_slide') for r in fr])} m, "
              f"the other foot slid {summ([r.get('fall_loaded_slide') for r in fr])} m; COM moved "
              f"{summ([r.get('fall_com_drift') for r in fr])} m; xi_true vs hull at the window start "
              f"{summ([r.get('fall_xi_true_hull_start') for r in fr])} m; fall direction · push "
              f"direction {summ([r.get('fall_dir_vs_push') for r in fr])}; a step in progress in the "
              f"window: {frac(fr, 'fall_phase_active')}; worst record error at the window start "
              f"{summ([r.get('fall_rec_err') for r in fr])} m")
        P(f"- after the last step the longest-unloaded foot was the one that stepped last: "
          f"{frac([r for r in rows if r.get('post_one_foot_s', 0) > 0.3], 'post_unloaded_is_last_swing')} "
          f"(runs with > 0.3 s one-foot time)")
        P(f"- valve isolations while up: {sum(1 for r in rows if (r.get('viso_up') or 0) > 0)} runs")
        P()
        P("| evidence | median [min, max] (n) |")
        P("|---|---|")
        for key, label in EVIDENCE[c]:
            P(f"| {label} `{key}` | {summ([r.get(key) for r in rows])} |")
        P()
        P("Examples (lowest run numbers of each sub-tag): " + ", ".join(
            f"{k} ({feats[k]['subclass'] or '—'})" for k in examples(ks, feats, 6)))
        P()

    P("## Failed (per class) against recovered stepping runs\n")
    P(f"Recovered: median [p90, max] (n) over the {len(rec_ids)} re-run recovered stepping runs. "
      "Failed classes: median (n).\n")
    present = [c for c, _ in CLASSES if any(cls[k] == c for k in failed_ids)]
    P("| feature | recovered | " + " | ".join(present) + " |")
    P("|---|---|" + "---|" * len(present))
    for key, label in COMPARE:
        rec_v = [feats[k].get(key) for k in rec_ids]
        if key == "s1_plan_dy":
            rec_v = [abs(v) for v in finite(rec_v)]
        cells = []
        for c in present:
            v = finite([feats[k].get(key) for k in failed_ids if cls[k] == c])
            if key == "s1_plan_dy":
                v = [abs(x) for x in v]
            cells.append(f"{statistics.median(v):.3g} ({len(v)})" if v else "–")
        P(f"| {label} `{key}` | {summ_rec(rec_v)} | " + " | ".join(cells) + " |")
    rec_rows = [feats[k] for k in rec_ids]
    P()
    P("Recovered final stance: " + ", ".join(
        f"{t} {sum(1 for r in rec_rows if r.get('final_stance') == t)}"
        for t in ("sensible", "wide", "diagonal", "wide+diagonal", "crossed/narrow")) + ".")
    P()
    P(f"Recovered: first swing foot downwind {frac(rec_rows, 'swing1_downwind')} (lateral pushes: "
      f"{frac([r for r in rec_rows if r['lateral']], 'swing1_downwind')}); second step fired by capture "
      f"{sum(1 for r in rec_rows if r.get('s2_reason') == 'capture')}, lift "
      f"{sum(1 for r in rec_rows if r.get('s2_reason') == 'lift')}, none "
      f"{sum(1 for r in rec_rows if r.get('s2_reason') is None)}; first plan at the reach bound "
      f"{frac(rec_rows, 's1_at_reach')}; lateral pushes {sum(1 for r in rec_rows if r['lateral'])}/{len(rec_rows)}.")
    P()
    P("## Every failed stepping run\n")
    cols = [("heading", 0), ("impulse", 1), ("trigger_delay", 2), ("pre_unloaded_max", 2),
            ("swing1", None), ("swing1_downwind", None), ("s1_plan_dx", 2), ("s1_plan_dy", 2),
            ("s1_land_err", 3), ("s1_xi_true_hull", 3), ("s2_reason", None), ("s2_since_touch1", 2),
            ("s2_xi_to_stance_true", 3), ("s2_step_len_plan", 2), ("s2_start_stale", 3),
            ("final_gap_x", 2), ("final_gap_y", 2), ("final_xi_true_hull", 3), ("post_one_foot_s", 2),
            ("post_lift_m", 3), ("t_fall", 2), ("fall_unloaded_side", None), ("fall_rec_err", 3),
            ("end_max_com_v", 3)]
    P("| run | class | sub | " + " | ".join(c for c, _ in cols) + " |")
    P("|---|---|---|" + "---|" * len(cols))
    for k in sorted(failed_ids, key=lambda k: (feats[k]["class"], k)):
        f = feats[k]
        P(f"| {k} | {f['class']} | {f['subclass']} | " + " | ".join(
            fmt(f.get(c), nd if nd is not None else 3) for c, nd in cols) + " |")


def examples(ks, feats, n):
    by = {}
    for k in sorted(ks):
        by.setdefault(feats[k]["subclass"], []).append(k)
    out = []
    while len(out) < min(n, len(ks)):
        for t in sorted(by, key=lambda t: -len(by[t])):
            if by[t]:
                out.append(by[t].pop(0))
                if len(out) >= n:
                    break
    return out


# ----------------------------------------------------------------------------------------------
# Main


def rerun(host_sim, spec, k, work):
    d = os.path.join(work, f"run-{k}")
    csv_path = os.path.join(d, "run.csv")
    res_path = os.path.join(d, "result.json")
    if not (os.path.exists(csv_path) and os.path.exists(res_path)):
        os.makedirs(d, exist_ok=True)
        p = subprocess.run(
            [host_sim, "campaign", spec, "--only-run", str(k), "--out", d],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        rec, _ = json.JSONDecoder().raw_decode(p.stdout.lstrip())
        with open(res_path, "w") as fo:
            json.dump(rec, fo)
    with open(res_path) as fi:
        rec = json.load(fi)
    return k, csv_path, rec


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("spec")
    ap.add_argument("--host-sim", default="target/release/host-sim")
    ap.add_argument("--work", default=None)
    ap.add_argument("--recovered", type=int, default=80)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="also write every run's features here")
    a = ap.parse_args()
    work = a.work or os.path.join(a.out, "classify")
    with open(os.path.join(a.out, "runs.jsonl")) as fi:
        runs = [json.loads(line) for line in fi if line.strip()]
    by_id = {r["run"]: r for r in runs}
    stepped = [r for r in runs if r["outcome"]["steps"] > 0]
    failed_ids = sorted(r["run"] for r in stepped if not r["outcome"]["recovered"])
    rec_all = sorted(r["run"] for r in stepped if r["outcome"]["recovered"])
    rec_ids = sorted(random.Random(a.seed).sample(rec_all, min(a.recovered, len(rec_all))))
    with ThreadPoolExecutor(2) as pool:
        done = list(pool.map(lambda k: rerun(a.host_sim, a.spec, k, work), failed_ids + rec_ids))
    feats, mismatch = {}, []
    for k, path, rec in done:
        o, c = by_id[k]["outcome"], rec["outcome"]
        if (o["recovered"], o["steps"]) != (c["recovered"], c["steps"]):
            mismatch.append(k)
        f = features(Log(path), by_id[k]["params"])
        f["viso_up"] = o.get("valve_isolations_while_up", 0)
        f["recovered"] = o["recovered"]
        f["steps_campaign"] = o["steps"]
        if not o["recovered"]:
            f["class"], f["subclass"] = classify(f)
        feats[k] = f
        print(f"parsed run {k}", file=sys.stderr)
    if a.json:
        with open(a.json, "w") as fo:
            json.dump(feats, fo, indent=0, default=str)
    report(a.out, a.spec, runs, feats, failed_ids, rec_ids, mismatch, a.host_sim)


if __name__ == "__main__":
    main()
