"""The Euro NCAP AEB Car-to-Car Rear suite in the protocol's own measures.

Each test point (``pipelines.sim.scenarios.euroncap_points``: CCRs, CCRm and CCRb at their
speeds, gaps and target decelerations) runs ``evaluate.euroncap.repeats`` times per training
seed, drowsy (the 0.5 s delay whenever the driver is) and alert. Per point: the share of runs
that avoided contact, the mean impact speed (the closing speed at contact, km/h) of those that
did not, and a **score in the protocol's style**: 1 for an avoided run, otherwise the relative
speed reduction ``1 - v_impact / v_ref`` (``v_ref``: the closing speed at the start for CCRs and
CCRm, the test speed for CCRb, whose target stops), averaged over runs. Per family and policy
the scores are summed over its points and reported as a share of the maximum. This is **not**
Euro NCAP's official weighting (its points per test speed and its colour bands); it keeps the
protocol's principle (avoidance counts fully, mitigation by the speed it takes off).

What our track does not model, and the report says so: lateral overlap (only 100 % is run; the
protocol also runs 50 % and 75 %, and -50 % / -75 % for CCRs and CCRm), the soft target's radar
signature (our radar sees a box), the robot driver's inputs (no accelerator pedal release or
driver braking: the policy drives throughout), and the protocol's end of test: our episode runs
its full length, so a collision after a standstill counts (stricter than the protocol).
"""

from __future__ import annotations

import pandas as pd

from ..settings import Settings
from ..sim.scenarios import euroncap_point, euroncap_points

POINT = ["kind", "vut_kmh", "target_kmh", "gap_m", "decel_mps2"]


def euroncap_size(cfg: Settings) -> int:
    """Scenarios of the suite: every test point ``repeats`` times."""
    return len(euroncap_points(cfg)) * cfg.evaluate.euroncap.repeats


def point_score(collision: bool, impact_kmh: float, ref_kmh: float) -> float:
    """1 avoided; otherwise the share of the reference closing speed taken off before contact."""
    if not collision:
        return 1.0
    return max(0.0, 1.0 - impact_kmh / ref_kmh) if ref_kmh > 0 else 0.0


def euroncap_table(df: pd.DataFrame, cfg: Settings) -> pd.DataFrame:
    """Per policy, condition and test point: runs, avoided share, mean impact speed, score."""
    sub = df[df.suite == "euroncap"].copy()
    if sub.empty:
        return pd.DataFrame()
    pts = pd.DataFrame([euroncap_point(int(s), cfg) for s in sub.scenario_id], index=sub.index)
    sub = pd.concat([sub, pts.drop(columns="kind")], axis=1)
    sub["impact_kmh"] = sub.impact_speed_mps * 3.6
    ref = (sub.vut_kmh - sub.target_kmh).where(sub.kind != "ccrb", sub.vut_kmh)
    sub["score"] = [point_score(bool(c), float(v), float(r)) for c, v, r in zip(sub.collision, sub.impact_kmh, ref)]
    rows = []
    for key, g in sub.groupby(["policy", "condition", *POINT], sort=False):
        hit = g[g.collision]
        rows.append(
            {
                **dict(zip(["policy", "condition", *POINT], key)),
                "runs": len(g),
                "avoided": round(float(1 - g.collision.mean()), 4),
                "impact_kmh_mean": round(float(hit.impact_kmh.mean()), 2) if len(hit) else 0.0,
                "score": round(float(g.score.mean()), 4),
            }
        )
    return pd.DataFrame(rows)


def _point_label(r: dict) -> str:
    if r["kind"] == "ccrb":
        return f"{r['gap_m']:g} m, -{r['decel_mps2']:g}"
    return f"{r['vut_kmh']:g}"


def euroncap_markdown(table: pd.DataFrame, cfg: Settings) -> list[str]:
    """The report's section: the score per family, then per test point the avoided share."""
    if table.empty:
        return []
    e = cfg.evaluate.euroncap
    out = [
        "## Euro NCAP AEB Car-to-Car Rear (a test suite: no agent is trained or selected on it)",
        "",
        f"CCRs (stationary target) at {', '.join(f'{v:g}' for v in e.ccrs_speeds_kmh)} km/h; CCRm (target at "
        f"{e.ccrm_target_kmh:g} km/h) at {', '.join(f'{v:g}' for v in e.ccrm_speeds_kmh)} km/h; both from "
        f"{e.start_ttc_s:g} s to impact. CCRb at {e.ccrb_speed_kmh:g} km/h, gaps "
        f"{', '.join(f'{g:g}' for g in e.ccrb_gaps_m)} m, target braking at "
        f"{', '.join(f'{d:g}' for d in e.ccrb_decels_mps2)} m/s² to a standstill. Full overlap only; "
        f"{e.repeats} run{'s' if e.repeats != 1 else ''} per point and training seed. Score in the protocol's "
        "style (not its official weights): 1 per avoided run, else the relative speed reduction before "
        "contact; per family as a share of its maximum. Not modelled: lateral overlap, the soft target's "
        "radar signature, the robot driver's inputs, and the end of test at standstill (a later collision "
        "counts here).",
        "",
        "| policy | condition | " + " | ".join(f"{k.upper()} score" for k in ("ccrs", "ccrm", "ccrb")) + " | all |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for (pol, cond), g in table.groupby(["policy", "condition"], sort=False):
        fam = g.groupby("kind", sort=False).score.mean()
        cells = [f"{100 * fam[k]:.1f} %" if k in fam else "-" for k in ("ccrs", "ccrm", "ccrb")]
        out.append(f"| {pol} | {cond} | " + " | ".join(cells) + f" | {100 * g.score.mean():.1f} % |")
    out.append("")
    for kind in ("ccrs", "ccrm", "ccrb"):
        k = table[table.kind == kind]
        if k.empty:
            continue
        labels = list(dict.fromkeys(_point_label(r) for r in k.to_dict("records")))
        unit = "gap, target decel. (m/s²)" if kind == "ccrb" else "test speed (km/h)"
        out += [
            f"### {kind.upper()}: avoided share per point, mean impact speed (km/h) where some were hit; {unit}",
            "",
            "| policy | condition | " + " | ".join(labels) + " |",
            "|---|---|" + "---:|" * len(labels),
        ]
        for (pol, cond), g in k.groupby(["policy", "condition"], sort=False):
            by = {_point_label(r): (float(r["avoided"]), float(r["impact_kmh_mean"])) for r in g.to_dict("records")}
            cells = [f"{100 * by[lab][0]:.0f}" + (f" ({by[lab][1]:.0f})" if by[lab][0] < 1 else "") for lab in labels]
            out.append(f"| {pol} | {cond} | " + " | ".join(cells) + " |")
        out.append("")
    return out
