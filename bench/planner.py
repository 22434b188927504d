"""Paper Table 5 (and App. C.3) from one run: the GRN planner against the non-informed baseline.

    python bench/planner.py --panda CKPT [--pr2-right CKPT --pr2-left CKPT] [--seeds 0-9] [--runs 1]
        [--budget 60] [--baseline-budget 60] [--big-baseline-budget 600] [--clock cpu|wall]
        [--families access,clutter,access-27,handover] [--methods grn,baseline] [--handover 40] [--out DIR]

Access (Panda) and Clutter (PR2, both arms): every seed of ``--seeds`` × ``--runs`` runs (run r uses
planner seed r) for each planner: success rate, mean planning time (s on ``--clock``: CPU seconds of
this process by default, successful and failed runs alike, replay excluded), GRN queries and
geometric-planner calls. access-27: seed 0, the GRN planner and the baseline (capped at
``--big-baseline-budget``; run it alone with ``--families access-27 --methods baseline`` in the
background). Handover: ``--handover`` positions, one GRN query per robot, precision / recall against
the geometric check, and a Fig.-10 picture.

Every solved plan is replayed with the exact checker (``tamp.replay``); a plan that fails the
replay counts as a failure. Before anything is timed, one untimed warm-up plan per robot family
loads the numba kernels (compiled once per checkout) so that no run pays for them; each model is
loaded once per family, outside the timer. Every run is appended to DIR/runs.jsonl as it finishes
(with the geometric planner's per-call log); the first solved plan of each family is drawn to
DIR/rollout-<family>.png.

    python bench/planner.py --tabulate DIR [DIR ...]

prints the Table 5 form from the runs.jsonl of earlier runs (e.g. one run's seeds split over
several processes on this 2-core machine), the same table and ratios, nothing re-run.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def parse_seeds(text: str) -> list[int]:
    """``"0-9"`` / ``"0,3,5"`` / ``"2"`` -> sorted distinct seeds."""
    out: set[int] = set()
    for part in text.split(","):
        a, _, b = part.strip().partition("-")
        out.update(range(int(a), int(b or a) + 1))
    return sorted(out)


def tabulate(rows: dict[tuple[str, str], list[dict]]) -> dict[str, dict]:
    """Print the Table 5 rows (and the baseline / GRN ratios) of run records; the summary dict."""
    summary: dict[str, dict] = {}
    print(f"{'problem':<10} {'method':<9} {'runs':>4} {'success':>8} {'time (s)':>9} {'GRN q.':>7} {'geo calls':>9}")
    for (family, method), recs in rows.items():
        ok = np.array([r["status"] == "solved" for r in recs])
        t = np.mean([r["time_s"] for r in recs])
        q = np.mean([r["grn_queries"] for r in recs])
        g = np.mean([r["geometric_calls"] for r in recs])
        summary[f"{family}/{method}"] = {"runs": len(recs), "success": float(ok.mean()), "time_s": float(t),
                                         "grn_queries": float(q), "geometric_calls": float(g),
                                         "clock": recs[0]["clock"]}  # fmt: skip
        print(f"{family:<10} {method:<9} {len(recs):>4} {100 * ok.mean():>7.0f}% {t:>9.2f} {q:>7.1f} {g:>9.1f}")
    for family in ("access", "clutter", "access-27"):
        gr, bl = summary.get(f"{family}/grn"), summary.get(f"{family}/baseline")
        if gr and bl:
            print(f"{family}: baseline / GRN planner = {bl['time_s'] / max(gr['time_s'], 1e-9):.1f}x time, "
                  f"{bl['geometric_calls'] / max(gr['geometric_calls'], 1e-9):.1f}x geometric calls")  # fmt: skip
    return summary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--panda", type=Path)
    ap.add_argument("--pr2-right", type=Path)
    ap.add_argument("--pr2-left", type=Path)
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-9"), help="instances, e.g. 0-9 or 0,2,5")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--budget", type=float, default=60.0, help="GRN planner budget per run (s)")
    ap.add_argument("--baseline-budget", type=float, default=60.0, help="baseline cap per run (s)")
    ap.add_argument("--big-baseline-budget", type=float, default=600.0, help="baseline cap on access-27 (s)")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu", help="budgets and times: CPU or wall s")
    ap.add_argument("--handover", type=int, default=40, help="sampled handover positions")
    ap.add_argument("--families", default="access,clutter,access-27,handover")
    ap.add_argument("--methods", default="grn,baseline")
    ap.add_argument("--out", type=Path, default=Path("out/bench-planner"))
    ap.add_argument(
        "--tabulate", type=Path, nargs="+", metavar="DIR", help="print the table of earlier runs' runs.jsonl"
    )
    a = ap.parse_args()
    if a.tabulate:
        recs = []
        for d in a.tabulate:
            f = d / "runs.jsonl"
            if not f.is_file():
                ap.error(f"{f}: no such file")
            recs += [json.loads(line) for line in f.read_text().splitlines() if line.strip()]
        print(f"Table 5 form from {len(recs)} runs in {', '.join(map(str, a.tabulate))}")
        rows: dict[tuple[str, str], list[dict]] = {}
        for r in recs:
            rows.setdefault((r["family"], r["method"]), []).append(r)
        tabulate(rows)
        return 0
    if a.panda is None:
        ap.error("--panda is required (unless --tabulate)")

    from grnfactory.tamp.handover import draw_handover, handover_query
    from grnfactory.tamp.planfile import draw_rollout
    from grnfactory.tamp.planner import GrnOracle, Settings, baseline_plan, grn_plan
    from grnfactory.tamp.problems import make_problem
    from grnfactory.tamp.replay import replay_plan

    families, methods = a.families.split(","), a.methods.split(",")
    if "clutter" in families and not (a.pr2_right and a.pr2_left):
        ap.error("clutter needs --pr2-right and --pr2-left")
    a.out.mkdir(parents=True, exist_ok=True)
    log = (a.out / "runs.jsonl").open("a")
    ck = {"panda": a.panda, "pr2_right": a.pr2_right, "pr2_left": a.pr2_left}
    rows: dict[tuple[str, str], list[dict]] = {}
    drawn: set[str] = set()
    oracles: dict[tuple[str, ...], GrnOracle] = {}

    def oracle(robots: tuple[str, ...]) -> GrnOracle:
        if robots not in oracles:  # loaded once per robot set, outside any timer
            oracles[robots] = GrnOracle({r: ck[r] for r in robots})
        return oracles[robots]

    def warm_up(family: str) -> None:
        """One untimed plan of the family's robots (numba kernels loaded, GRN model loaded)."""
        problem = make_problem(family, 0)
        s = Settings(budget_s=30.0, clock=a.clock, max_actions=1)
        if "grn" in methods:
            grn_plan(problem, oracle(problem.robots), s, seed=999)
        else:
            baseline_plan(problem, s, seed=999, max_depth=0)

    def run(family: str, seed: int, rep: int, method: str, budget: float) -> dict:
        problem = make_problem(family, seed)
        s = Settings(budget_s=budget, clock=a.clock)
        if method == "grn":
            res = grn_plan(problem, oracle(problem.robots), s, seed=rep)
        else:
            res = baseline_plan(problem, s, seed=rep)
        rec = {"family": family, "seed": seed, "run": rep, "method": method, "status": res.status,
               "time_s": res.time_s, "clock": a.clock, "grn_queries": res.grn_queries,
               "geometric_calls": res.geometric_calls, "actions": len(res.steps) // 2, "budget_s": budget,
               "message": res.message}  # fmt: skip
        if res.status == "solved":
            issues = replay_plan(problem, res.steps)
            rec["replay"] = "ok" if not issues else issues[:3]
            if issues:  # never count a plan the exact replay rejects
                rec["status"] = "replay_failed"
            elif family not in drawn:
                drawn.add(family)
                draw_rollout(
                    problem, res.steps, a.out / f"rollout-{family}.png", f"{family} seed {seed}: {method} planner"
                )
        rec["calls"] = [c.to_dict() for c in res.calls]
        rec["trace"] = res.trace
        log.write(json.dumps(rec) + "\n")
        log.flush()
        print(f"  {family} seed {seed} run {rep} {method}: {rec['status']} {res.time_s:.1f} s, "
              f"{res.grn_queries} GRN, {res.geometric_calls} geo, {rec['actions']} actions"
              + (f", replay {rec['replay'] if rec['replay'] == 'ok' else 'FAILED'}" if "replay" in rec else ""),
              flush=True)  # fmt: skip
        rows.setdefault((family, method), []).append(rec)
        return rec

    t0 = time.perf_counter()
    for family in ("access", "clutter"):
        if family not in families:
            continue
        warm_up(family)
        for seed in a.seeds:
            for rep in range(a.runs):
                if "grn" in methods:
                    run(family, seed, rep, "grn", a.budget)
                if "baseline" in methods:
                    run(family, seed, rep, "baseline", a.baseline_budget)
    if "access-27" in families:
        warm_up("access")
        if "grn" in methods:
            run("access-27", 0, 0, "grn", a.budget)
        if "baseline" in methods:
            run("access-27", 0, 0, "baseline", a.big_baseline_budget)
    ho = None
    if "handover" in families:
        problem = make_problem("handover", 0)
        ho = handover_query(problem, a.panda, n=a.handover, seed=0)
        draw_handover(problem, ho, a.out / "handover.png")
        (a.out / "handover.json").write_text(json.dumps(ho) + "\n")

    print(f"\nTable 5 form ({time.perf_counter() - t0:.0f} s wall in all; {a.clock} clock; GRN planner budget "
          f"{a.budget:.0f} s, baseline cap {a.baseline_budget:.0f} s)")  # fmt: skip
    summary = tabulate(rows)
    if ho is not None:
        print(f"handover: {len(ho['positions'])} positions, {100 * ho['fraction_predicted']:.0f}% predicted feasible "
              f"({ho['grn_queries']} GRN queries, {ho['grn_time_s']:.2f} s), {100 * ho['fraction_feasible']:.0f}% "
              f"geometrically feasible ({ho['geometric_time_s']:.1f} s); precision {ho['precision']:.2f}, "
              f"recall {ho['recall']:.2f}")  # fmt: skip
        summary["handover"] = {k: v for k, v in ho.items() if not isinstance(v, list)}
    name = "summary.json" if set(families) >= {"access", "clutter"} else f"summary-{'-'.join(families)}.json"
    (a.out / name).write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
