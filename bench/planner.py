"""Paper Table 5 (and App. C.3) from one run: the GRN planner against the non-informed baseline.

    python bench/planner.py --panda CKPT --pr2-right CKPT --pr2-left CKPT [--instances 10] [--runs 1]
        [--budget 120] [--baseline-budget 60] [--big-baseline-budget 300] [--handover 40] [--out DIR]

Access (Panda) and Clutter (PR2, both arms): ``--instances`` seeds × ``--runs`` runs (run r uses
planner seed r) for each planner: success rate, mean planning time (s, successful and failed runs
alike, replay excluded), GRN queries and geometric-planner calls. access-27: one instance, GRN
planner and baseline (capped at ``--big-baseline-budget``). Handover: ``--handover`` positions, one
GRN query per robot, precision / recall against the geometric check, and a Fig.-10 picture. Every
run is appended to DIR/runs.jsonl as it finishes; the first solved plan of each family is replayed
with the exact checker (must print "replay ok") and drawn to DIR/rollout-<family>.png.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--panda", type=Path, required=True)
    ap.add_argument("--pr2-right", type=Path, required=True)
    ap.add_argument("--pr2-left", type=Path, required=True)
    ap.add_argument("--instances", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0, help="first instance (to resume a run)")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--budget", type=float, default=120.0, help="GRN planner budget per run (s)")
    ap.add_argument("--baseline-budget", type=float, default=60.0, help="baseline cap per run (s)")
    ap.add_argument("--big-baseline-budget", type=float, default=300.0, help="baseline cap on access-27 (s)")
    ap.add_argument("--handover", type=int, default=40, help="sampled handover positions")
    ap.add_argument("--families", default="access,clutter,access-27,handover")
    ap.add_argument("--out", type=Path, default=Path("out/bench-planner"))
    a = ap.parse_args()

    from grnfactory.tamp.handover import draw_handover, handover_query
    from grnfactory.tamp.planfile import draw_rollout
    from grnfactory.tamp.planner import GrnOracle, Settings, baseline_plan, grn_plan
    from grnfactory.tamp.problems import make_problem
    from grnfactory.tamp.replay import replay_plan

    a.out.mkdir(parents=True, exist_ok=True)
    log = (a.out / "runs.jsonl").open("a")
    ck = {"panda": a.panda, "pr2_right": a.pr2_right, "pr2_left": a.pr2_left}
    families = a.families.split(",")
    rows: dict[tuple[str, str], list[dict]] = {}
    drawn: set[str] = set()

    def run(family: str, seed: int, rep: int, method: str, budget: float) -> dict:
        problem = make_problem(family, seed)
        s = Settings(budget_s=budget)
        if method == "grn":
            res = grn_plan(problem, GrnOracle({r: ck[r] for r in problem.robots}), s, seed=rep)
        else:
            res = baseline_plan(problem, s, seed=rep)
        rec = {"family": family, "seed": seed, "run": rep, "method": method, "status": res.status,
               "time_s": res.time_s, "grn_queries": res.grn_queries, "geometric_calls": res.geometric_calls,
               "actions": len(res.steps) // 2, "budget_s": budget}  # fmt: skip
        if res.status == "solved" and family not in drawn:
            drawn.add(family)
            issues = replay_plan(problem, res.steps)
            rec["replay"] = issues[:3]
            print(f"  {family} seed {seed}: replay {'ok' if not issues else 'FAILED: ' + issues[0]}", flush=True)
            draw_rollout(problem, res.steps, a.out / f"rollout-{family}.png", f"{family} seed {seed}: {method} planner")
        log.write(json.dumps(rec) + "\n")
        log.flush()
        print(f"  {family} seed {seed} run {rep} {method}: {res.status} {res.time_s:.1f} s, "
              f"{res.grn_queries} GRN, {res.geometric_calls} geo, {rec['actions']} actions", flush=True)  # fmt: skip
        rows.setdefault((family, method), []).append(rec)
        return rec

    t0 = time.perf_counter()
    for family in ("access", "clutter"):
        if family not in families:
            continue
        for seed in range(a.first_seed, a.first_seed + a.instances):
            for rep in range(a.runs):
                run(family, seed, rep, "grn", a.budget)
                run(family, seed, rep, "baseline", a.baseline_budget)
    if "access-27" in families:
        run("access-27", 0, 0, "grn", a.budget)
        run("access-27", 0, 0, "baseline", a.big_baseline_budget)
    ho = None
    if "handover" in families:
        problem = make_problem("handover", 0)
        ho = handover_query(problem, a.panda, n=a.handover, seed=0)
        draw_handover(problem, ho, a.out / "handover.png")
        (a.out / "handover.json").write_text(json.dumps(ho) + "\n")

    print(f"\nTable 5 form ({time.perf_counter() - t0:.0f} s in all; baseline capped at {a.baseline_budget:.0f} s, "
          f"GRN planner budget {a.budget:.0f} s)")  # fmt: skip
    print(f"{'problem':<10} {'method':<9} {'runs':>4} {'success':>8} {'time (s)':>9} {'GRN q.':>7} {'geo calls':>9}")
    summary = {}
    for (family, method), recs in rows.items():
        ok = np.array([r["status"] == "solved" for r in recs])
        t = np.mean([r["time_s"] for r in recs])
        q = np.mean([r["grn_queries"] for r in recs])
        g = np.mean([r["geometric_calls"] for r in recs])
        summary[f"{family}/{method}"] = {"runs": len(recs), "success": float(ok.mean()), "time_s": float(t),
                                         "grn_queries": float(q), "geometric_calls": float(g)}  # fmt: skip
        print(f"{family:<10} {method:<9} {len(recs):>4} {100 * ok.mean():>7.0f}% {t:>9.1f} {q:>7.1f} {g:>9.1f}")
    for family in ("access", "clutter", "access-27"):
        gr, bl = summary.get(f"{family}/grn"), summary.get(f"{family}/baseline")
        if gr and bl:
            print(f"{family}: baseline / GRN planner = {bl['time_s'] / max(gr['time_s'], 1e-9):.1f}x time, "
                  f"{bl['geometric_calls'] / max(gr['geometric_calls'], 1e-9):.1f}x geometric calls")  # fmt: skip
    if ho is not None:
        print(f"handover: {len(ho['positions'])} positions, {100 * ho['fraction_predicted']:.0f}% predicted feasible "
              f"({ho['grn_queries']} GRN queries, {ho['grn_time_s']:.2f} s), {100 * ho['fraction_feasible']:.0f}% "
              f"geometrically feasible ({ho['geometric_time_s']:.1f} s); precision {ho['precision']:.2f}, "
              f"recall {ho['recall']:.2f}")  # fmt: skip
        summary["handover"] = {k: v for k, v in ho.items() if not isinstance(v, list)}
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
