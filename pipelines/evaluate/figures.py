"""The evaluation's figures: vehicle dynamics and the drowsy / alert pair that differs most."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import pyplot


def plot_dynamics(traces: dict, path: Path, step_s: float, title: str) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    gap_top = 0.0
    for cond, color in (("alert", "tab:blue"), ("drowsy", "tab:orange")):
        tr = traces.get(cond)
        if not tr or tr["ego_speed"].shape[1] == 0:
            continue
        t = np.arange(tr["ego_speed"].shape[0]) * step_s
        v = tr["ego_speed"]
        axes[0].plot(t, np.nanmean(v, 1), color=color, label=f"ego speed ({cond})")
        # bands stay inside the physical range: a speed is >= 0, a command in [0, 1]
        axes[0].fill_between(
            t,
            np.clip(np.nanmean(v, 1) - np.nanstd(v, 1), 0, None),
            np.nanmean(v, 1) + np.nanstd(v, 1),
            color=color,
            alpha=0.2,
        )
        g = tr["gap"]
        lo, hi = np.nanpercentile(g, 10, axis=1), np.nanpercentile(g, 90, axis=1)
        axes[1].plot(t, np.nanmean(g, 1), color=color, label=f"relative distance ({cond}, mean)")
        axes[1].fill_between(t, lo, hi, color=color, alpha=0.15, label=f"10-90th percentile ({cond})")
        gap_top = max(gap_top, float(np.nanmax(hi)))
        for key, ls in (("throttle", "-"), ("brake", "--")):
            m, sd = np.nanmean(tr[key], 1), np.nanstd(tr[key], 1)
            axes[2].plot(t, m, ls, color=color, label=f"{key} ({cond})")
            axes[2].fill_between(t, np.clip(m - sd, 0, 1), np.clip(m + sd, 0, 1), color=color, alpha=0.1)
    axes[0].set_ylabel("speed (m/s)")
    axes[1].set_ylabel("gap (m)")
    if np.isfinite(gap_top) and gap_top > 0:
        axes[1].set_ylim(0, gap_top * 1.05)  # the band's scale, not the outliers': the means stay readable
    axes[2].set_ylim(-0.02, 1.02)
    axes[2].set(ylabel="command (0-1)", xlabel="time (s)")
    axes[0].set_title(title)
    for a in axes:
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8, ncols=2)
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def plot_pair(alert: dict, drowsy: dict, path: Path, step_s: float, title: str) -> None:
    import textwrap

    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.0), sharex=True)
    # the long description once, wrapped to the figure's width; the panels keep short titles
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=9)
    for ax, tr, name in ((axes[0], alert, "(a) alert driver"), (axes[1], drowsy, "(b) drowsy driver")):
        t = np.arange(tr["ego_speed"].shape[0]) * step_s
        ax.plot(t, tr["ego_speed"], label="ego speed (m/s)")
        ax.plot(t, tr["lead_speed"], label="lead speed (m/s)")
        ax.plot(t, np.clip(tr["gap"], 0, None) / 4, "k:", lw=0.8, label="gap / 4 (m)")
        ax2 = ax.twinx()
        ax2.plot(t, tr["throttle"], "g-", lw=0.8, label="throttle")
        ax2.plot(t, tr["brake"], "r-", lw=0.8, label="brake")
        ax2.set_ylim(-0.05, 1.05)
        ax2.set_ylabel("command (0-1)")
        th = np.nan_to_num(tr["theta_detected"]) > 0.5
        # θ comes from the detector's timeline of a real (synthetic) drive: in the alert run it is
        # a false alarm, which the panel says rather than leaving the shading unexplained
        kind = "false alarms" if name.startswith("(a)") else "detections"
        ax.fill_between(
            t,
            0,
            1,
            where=th,
            transform=ax.get_xaxis_transform(),
            color="orange",
            alpha=0.15,
            label=f"θ = 1 (detector; {kind}, {th.mean() * 100:.0f} % of the time)",
        )
        ax.set(ylabel="speed (m/s)", title=name)
        ax.legend(loc="upper left", fontsize=8)
        ax2.legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def figures(df, dyn, first_policy, shown_seeds, suites, tmp: Path, step_s: float) -> None:
    """Dynamics of the first policy's successful episodes; one drowsy / alert pair that differs."""
    su = "stress" if "stress" in suites else suites[0]
    first = df[
        (df.policy == first_policy)
        & (df.suite == su)
        & (df.agent_seed == df[df.policy == first_policy].agent_seed.min())
    ]
    d = first[first.condition == "drowsy"].set_index("scenario_id").loc[shown_seeds]
    a = first[first.condition == "alert"].set_index("scenario_id").loc[shown_seeds]
    ok = d.success_paper.to_numpy() & a.success_paper.to_numpy()
    successful = {c: {k: v[:, ok[: v.shape[1]]] for k, v in dyn[(su, c)].items()} for c in ("drowsy", "alert")}
    plot_dynamics(
        successful,
        tmp / "vehicle_dynamics.png",
        step_s,
        f"{first_policy}, suite {su}: successful episodes, mean ± std clipped to the physical range "
        "(gap: 10-90th percentile)",
    )
    # the pair to show: the scenario where the drowsy run differs most from the alert one
    # (time below d_min, then return), preferring pairs that both survived
    score = (
        np.abs(d.time_below_dmin_s.to_numpy() - a.time_below_dmin_s.to_numpy()) * 1000
        + np.abs(d["return"].to_numpy() - a["return"].to_numpy())
    ) + ok * 1e9
    pick = int(np.argmax(score))
    plot_pair(
        {k: v[:, pick] for k, v in dyn[(su, "alert")].items()},
        {k: v[:, pick] for k, v in dyn[(su, "drowsy")].items()},
        tmp / "drowsiness_impact.png",
        step_s,
        f"{first_policy}, {d.kind.iloc[pick]} scenario {shown_seeds[pick]}, the pair that differs most "
        f"(drowsy: {d.time_below_dmin_s.iloc[pick]:.2f} s below d_min, return {d['return'].iloc[pick]:.0f}; alert: "
        f"{a.time_below_dmin_s.iloc[pick]:.2f} s, {a['return'].iloc[pick]:.0f})",
    )
