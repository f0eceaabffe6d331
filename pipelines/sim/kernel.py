"""The simulator's compiled step (``_advance``, numba) and its named parameters: the action table,
the vehicle and reward arrays' positions and the reward's terms. ``sim.core.BatchedSimulator``
calls it once per decision for every scenario of a batch."""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit


# The compiled kernel's parameters, by name: positions in the float arrays it receives, as
# IntEnums, which numba folds into constant indices (``rw[RW.collision]`` compiles to what
# ``rw[3]`` did, with no dispatch cost), so a reordering cannot silently swap two terms.
class VEH(IntEnum):
    """Positions in the kernel's vehicle array."""

    mass_kg = 0
    max_tractive_force_n = 1
    max_power_w = 2
    max_brake_force_n = 3
    drag_n_per_mps2 = 4  # 0.5 rho c_d A: aerodynamic drag force per (m/s)^2
    rolling_resistance = 5
    mu_g = 6  # the road's default tyre-road limit (m/s^2); scenarios may lower it per slot
    gravity = 7


class RW(IntEnum):
    """Positions in the kernel's reward array: the ``sim.reward`` keys it reads."""

    d_min_floor_m = 0
    headway_s = 1
    buffer_m = 2
    collision = 3
    pressure_change = 4
    unsafe_distance = 5
    safe_distance = 6
    smooth_braking = 7
    smooth_threshold = 8
    start_bonus = 9
    idle_penalty = 10
    lagging = 11
    lagging_margin_m = 12
    catch_up = 13
    completion_bonus = 14
    drowsy_headway_s = 15
    required_decel = 16
    required_decel_from = 17
    smooth_only_when_safe = 18
    catch_up_moving_only = 19
    jerk = 20
    jerk_scale_mps3 = 21
    jerk_only_when_safe = 22
    throttle_change = 23
    jerk_gate_hold_s = 24
    drowsy_band_always = 25
    approach_decel_mps2 = 26
    catch_up_margin_m = 27


# the six actions of the paper: (throttle, brake pressure)
ACTIONS = np.array([[0.0, 1.0], [0.0, 0.7], [0.0, 0.4], [0.0, 0.2], [0.0, 0.0], [1.0, 0.0]])
ACTION_NAMES = ["brake 1.0", "brake 0.7", "brake 0.4", "brake 0.2", "coast", "full throttle"]
FULL_THROTTLE = 5
COAST = 4
FULL_BRAKE = 0
N_ACTIONS = len(ACTIONS)


class TERM(IntEnum):
    """The reward's terms: rows of the kernel's ``terms``."""

    collision = 0
    pressure_change = 1
    unsafe_distance = 2
    safe_distance = 3
    smooth_braking = 4
    start = 5
    lagging = 6
    catch_up = 7
    completion = 8
    required_decel = 9
    jerk = 10
    throttle_change = 11


REWARD_TERMS = [t.name for t in TERM]  # per-term rewards, as ``info['reward_terms']`` names them
N_TERMS = len(TERM)


@njit(cache=True)
def _advance(
    chosen,
    impaired,
    history,
    delay,
    t,
    k,
    n_sim,
    n_decisions,
    dt,
    a_thr,
    a_brk,
    veh,
    rw,
    lead_v_all,
    thr,
    brk,
    ego_x,
    ego_v,
    lead_x,
    prev_brake_cmd,
    prev_excess,
    prev_acc,
    prev_throttle_cmd,
    since_danger,
    length,
    mu_g_slot,
    cut_step,
    cut_frac,
    lead_start,
):
    """One decision step of every slot, in place: the FIFO of decisions, ``k`` simulation steps of
    the dynamics and the reward terms (rows in ``REWARD_TERMS`` order)."""
    m, fmax, pmax, fbmax = (
        veh[VEH.mass_kg],
        veh[VEH.max_tractive_force_n],
        veh[VEH.max_power_w],
        veh[VEH.max_brake_force_n],
    )
    rho_cda, crr, grav = veh[VEH.drag_n_per_mps2], veh[VEH.rolling_resistance], veh[VEH.gravity]
    B = chosen.shape[0]
    executed = np.empty(B, np.int64)
    collided = np.zeros(B, np.bool_)
    truncated = np.zeros(B, np.bool_)
    gap, lead_v, d_min, d_max = np.empty(B), np.empty(B), np.empty(B), np.empty(B)
    terms = np.zeros((N_TERMS, B))
    step_s = k * dt  # one decision step
    # jerk_gate_hold_s in decision steps: the hold covers the whole steps that fit in it
    hold_steps = np.floor(rw[RW.jerk_gate_hold_s] / step_s + 1e-6)
    for b in range(B):
        for j in range(history.shape[1] - 1, 0, -1):  # FIFO of decisions: column j holds the choice j steps ago
            history[b, j] = history[b, j - 1]
        history[b, 0] = chosen[b]
        ex = history[b, delay] if impaired[b] else chosen[b]
        executed[b] = ex
        thr_cmd, brk_cmd = ACTIONS[ex, 0], ACTIONS[ex, 1]
        hit = False
        mu_g = mu_g_slot[b]
        v_start = ego_v[b]
        for j in range(k):
            thr[b] += (thr_cmd - thr[b]) * a_thr
            brk[b] += (brk_cmd - brk[b]) * a_brk
            v = ego_v[b]
            f_trac = min(thr[b] * min(fmax, pmax / max(v, 0.1)), mu_g * m)
            f_brake = min(brk[b] * fbmax, mu_g * m)
            f_res = rho_cda * v * v + (crr * m * grav if v > 0 else 0.0)
            acc = (f_trac - f_brake - f_res) / m
            if v <= 0 and acc < 0:  # no reversing
                acc = 0.0
            v_new = max(v + acc * dt, 0.0)
            ego_x[b] += 0.5 * (v + v_new) * dt
            ego_v[b] = v_new
            idx = min(t[b] * k + j + 1, n_sim)
            lead_x[b] += 0.5 * (lead_v_all[b, idx - 1] + lead_v_all[b, idx]) * dt
            if idx == cut_step[b]:  # a new vehicle becomes the lead (cut-in, or revealed by a cut-out)
                g_now = lead_x[b] - ego_x[b] - length
                if g_now > 0:
                    new_x = ego_x[b] + length + cut_frac[b] * g_now
                    lead_start[b] += new_x - lead_x[b]  # lead distance stays continuous for keep-up
                    lead_x[b] = new_x
            hit = hit or (lead_x[b] - ego_x[b] - length <= 0)
        t[b] += 1
        v = ego_v[b]
        g = lead_x[b] - ego_x[b] - length
        lv = lead_v_all[b, min(t[b] * k, n_sim)]
        lo = max(
            rw[RW.d_min_floor_m], rw[RW.headway_s] * v
        )  # the paper's d_min (reported, and the evaluation's metric)
        hi = lo + rw[RW.buffer_m]
        # the reward's band: while the executed actions are delayed, the two-second rule grows by
        # drowsy_headway_s (0: the paper's band); the reaction time it budgets for is longer
        # drowsy_band_always: the drowsy band whatever the driver's state (an agent taught to budget
        # for a delay that a detector's miss would hide; README "Making the agent learn" 13. and 15.)
        band = 1.0 if rw[RW.drowsy_band_always] != 0 or impaired[b] else 0.0
        lo_r = max(rw[RW.d_min_floor_m], (rw[RW.headway_s] + rw[RW.drowsy_headway_s] * band) * v)
        hi_r = lo_r + rw[RW.buffer_m]
        # catch_up_margin_m (0: from d_max): catch_up pays only for the gap beyond d_max + this
        excess = max(g - hi_r - rw[RW.catch_up_margin_m], 0.0)
        dp = abs(brk_cmd - prev_brake_cmd[b])
        # beyond the paper: the deceleration that still stops the closing in the gap left,
        # v_rel^2 / 2d, as a fraction of the road's mu g (1: only full braking avoids the
        # collision). The paper's terms pay alike for braking now and braking too late after a
        # cut-in; this one grows every step the closing goes on (0 disables it).
        closing = v - lv
        # beyond the paper (0: off): IDM's dynamic gap (Treiber, Hennecke & Helbing 2000), the
        # reward's d_min grows by v x closing / (2 approach_decel_mps2) while closing in, so a
        # fast approach is already "too close" at a gap that would be safe to follow at. Only
        # unsafe_distance / safe_distance see it: catch_up and lagging keep the static band,
        # which does not move when the agent speeds up (else catch_up would pay for closing faster)
        ad = rw[RW.approach_decel_mps2]
        lo_dyn = lo_r + (v * closing / (2.0 * ad) if ad > 0 and closing > 0 else 0.0)
        need = closing * closing / (2.0 * max(g, 0.1)) / mu_g if closing > 0 else 0.0
        danger = max(need - rw[RW.required_decel_from], 0.0)
        gentle_ok = rw[RW.smooth_only_when_safe] == 0 or danger == 0
        trunc = t[b] >= n_decisions and not hit
        terms[TERM.collision, b] = -rw[RW.collision] * hit
        terms[TERM.pressure_change, b] = -rw[RW.pressure_change] * dp
        terms[TERM.unsafe_distance, b] = -rw[RW.unsafe_distance] * (g < lo_dyn)
        terms[TERM.safe_distance, b] = rw[RW.safe_distance] * (lo_dyn <= g <= hi_r)
        terms[TERM.smooth_braking, b] = rw[RW.smooth_braking] * (
            brk_cmd > 0 and dp <= rw[RW.smooth_threshold] and lv - v < 0 and gentle_ok
        )
        # start shaping only while the lead is moving away: never a push towards a stopped lead
        if v < 0.5 and g > hi_r and lv > 0.5:
            terms[TERM.start, b] = rw[RW.start_bonus] if thr_cmd > 0 else -rw[RW.idle_penalty]
        # beyond the paper (0 disables it): falling behind a moving lead is not "safe", it is not following
        terms[TERM.lagging, b] = -rw[RW.lagging] * (g > hi_r + rw[RW.lagging_margin_m] and lv > 0.5)
        # beyond the paper (0 disables it): metres of excess gap (beyond d_max) closed this step.
        # With gamma 0.9-0.95 (0.5-1 s of horizon at 20 Hz) a flat lagging penalty cannot tell the agent
        # that throttle now shortens the gap seconds later; this term pays for it immediately.
        # catch_up_moving_only: not towards a stopped vehicle, where "closing the excess gap" pays
        # for creeping up to it (README, "Making the agent learn")
        moving = rw[RW.catch_up_moving_only] == 0 or lv > 0.5
        terms[TERM.catch_up, b] = rw[RW.catch_up] * (prev_excess[b] - excess) * moving
        terms[TERM.completion, b] = rw[RW.completion_bonus] * trunc
        terms[TERM.required_decel, b] = -rw[RW.required_decel] * min(danger, 2.0)
        # beyond the paper (0 disables it): comfort, the squared jerk of this decision step over
        # the previous one's, in units of jerk_scale_mps3 (Zhu et al. 2020's comfort feature; the
        # evaluation's RMS jerk is the same difference of decision-step accelerations). The
        # paper's pressure_change sees only the brake, so throttle <-> coast toggles cost nothing.
        acc = (v - v_start) / step_s
        # jerk_only_when_safe: not while required_decel sees danger (the braking a cut-in calls
        # for is not discomfort to train away: ungated, weight 2 taught the agent to brake too
        # little, README "Making the agent learn" 14.)
        # jerk_gate_hold_s keeps the gate shut that long after the last danger step: the danger
        # clears within a step or two of braking hard, and the rest of the emergency (the ramp,
        # the release, coming to rest) would otherwise be charged as calm driving (README 15.)
        since_danger[b] = 0.0 if danger > 0 else since_danger[b] + 1.0
        calm = rw[RW.jerk_only_when_safe] == 0 or since_danger[b] > hold_steps
        if prev_acc[b] == prev_acc[b] and calm:  # NaN on an episode's first step: no previous acceleration
            jerk = (acc - prev_acc[b]) / step_s / rw[RW.jerk_scale_mps3]
            terms[TERM.jerk, b] = -rw[RW.jerk] * jerk * jerk
        prev_acc[b] = acc
        # beyond the paper (0 disables it): the paper's beta for the other pedal, per unit of
        # throttle change (the six actions know only full throttle and coast, so holding a speed
        # is a toggle between them). At 1.0 it did not lower the evaluation's RMS jerk (README,
        # "Making the agent learn" 14.), so it stays off.
        terms[TERM.throttle_change, b] = -rw[RW.throttle_change] * abs(thr_cmd - prev_throttle_cmd[b])
        prev_throttle_cmd[b] = thr_cmd
        prev_brake_cmd[b] = brk_cmd
        prev_excess[b] = excess
        collided[b], truncated[b], gap[b], lead_v[b], d_min[b], d_max[b] = hit, trunc, g, lv, lo, hi
    return executed, collided, truncated, gap, lead_v, d_min, d_max, terms
