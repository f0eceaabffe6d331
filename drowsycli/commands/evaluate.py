"""`drowsy evaluate` and `drowsy report`."""

from __future__ import annotations

from typing import Optional

import typer

from pipelines.inputs import count, given, name_list
from pipelines.stages import results_of

from ..app import FLAG, State, app, guarded
from ..ui import out


@app.command()
@guarded
def evaluate(
    ctx: typer.Context,
    scenarios: Optional[int] = typer.Option(None, "--scenarios", help="Scenarios (default: evaluate.scenarios)."),
    policies: Optional[str] = typer.Option(
        None,
        "--policies",
        help="Comma-separated: dd-dqn,dd-dqn-blind,dqn,double,dueling,idm,idm-aware,idm-cautious,rule, "
        "idm-reactive (needs sim.observation.reaction_cue_s) (default: evaluate.policies).",
    ),
    robustness: Optional[bool] = typer.Option(
        None, "--robustness/--no-robustness", help="Run the robustness studies (default: evaluate.robustness)."
    ),
    suite: Optional[str] = typer.Option(
        None, "--suite", help="paper | stress | euroncap | all (default: evaluate.suite)."
    ),
    drowsiness: Optional[str] = typer.Option(
        None, "--drowsiness", help="detector | scripted (θ = truth; default: evaluate.drowsiness)."
    ),
    force: bool = typer.Option(False, metavar=FLAG, help="Recompute even on a cache hit."),
) -> None:
    """Paired drowsy / alert evaluation: success (two definitions), safety metrics, figures."""

    st: State = ctx.obj
    over: dict = {}
    if robustness is not None:
        over["robustness"] = robustness
    if drowsiness is not None:
        over["drowsiness"] = drowsiness
    cfg = st.config({"evaluate": over} if over else None)
    names = cfg.evaluate.policies if policies is None else name_list(policies, "--policies", "policy names")
    suite = given(suite, "--suite", "paper, stress, euroncap or all")
    n = cfg.evaluate.scenarios if scenarios is None else count(scenarios, "--scenarios", "evaluate.scenarios")
    from pipelines.evaluate import check_policies
    from pipelines.evaluate import validate as validate_evaluation

    validate_evaluation(cfg, suite or cfg.evaluate.suite, n)  # before torch and the upstream stages
    check_policies(cfg, names)
    from pipelines.pipeline import export_results

    request = {"policies": tuple(names), "n_scenarios": n, "suite": suite}
    resolve = st.resolver()
    st.announce("evaluate", {"evaluate"}, lambda: resolve("evaluate", cfg, **request), cfg)
    art = resolve("evaluate", cfg, force=force, **request)
    results = export_results(cfg, [art], results_of("evaluate"))
    for row in art.summary["table"]:
        out.print(
            f"{row['suite']:>8s} {row['policy']:>12s} {row['condition']:>6s}: "
            f"success {row['success_paper']:.3f} (paper def.), "
            f"{row['success_ours']:.3f} (ours) {row['success_ours_ci']}; below d_min "
            f"{row['time_below_dmin_total_s']:.1f} s total; return mean {row['return_mean']:.0f}"
        )
    out.print(f"tables and figures: {results}/evaluation.md")


@app.command()
@guarded
def report(ctx: typer.Context) -> None:
    """Collect the latest artefact of every stage into results/report.md and results/report.html."""
    from pipelines.report import build_report

    st: State = ctx.obj
    cfg = st.config()
    md, html, missing = build_report(cfg, st.store(), config_path=st.config_path)
    if missing:
        out.print("missing stages (listed in the report): " + ", ".join(missing))
    out.print(f"report: {md} and {html}")
