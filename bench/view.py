"""Viewer page: HTML size and time to first full render in headless Chromium (real time, SwiftShader).

A panda-3d-20 scene (20 movable, ~40 fixed boxes) is generated and annotated here, its page written
with `grnfactory view`, and opened headless; the page reports performance.now() (ms since navigation
start) once Plotly has drawn and the robot is placed. Baseline in the same run: a page with the same
embedded plotly.js bundle and a trivial 3D scatter (what any Plotly page costs to open).

Usage: python bench/view.py [--repeat 3] [--wait MS] [--keep DIR]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def baseline_page(path: Path) -> Path:
    import plotly

    path.write_text(
        '<!DOCTYPE html><html><head><meta charset="utf-8"></head><body><div id="p" style="height:700px"></div>'
        '<div id="grn-status" data-ready="0"></div>'
        f"<script>{plotly.offline.get_plotlyjs()}</script><script>"
        'Plotly.newPlot("p",[{type:"scatter3d",mode:"markers",x:[0,1],y:[0,1],z:[0,1]}]).then(function(){'
        "requestAnimationFrame(function(){requestAnimationFrame(function(){var s=document.getElementById("
        '"grn-status");s.dataset.renderMs=String(Math.round(performance.now()));s.dataset.ready="1";});});});'
        "</script></body></html>"
    )
    return path


def render_ms(html: Path, repeat: int, wait_ms: int) -> list[float]:
    from grnfactory.view.browser import load_page

    out = []
    for _ in range(repeat):
        st = load_page(html, budget_ms=None, wait_ms=wait_ms).status()
        if st.get("data-ready") != "1":
            raise SystemExit(f"{html}: page not ready after {wait_ms / 1000:.0f} s of real time (raise --wait)")
        out.append(float(st["data-render-ms"]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--wait", type=int, default=60000, help="Real time (ms) Chromium waits before reading.")
    ap.add_argument("--keep", type=Path, default=None, help="Keep the dataset and pages here.")
    args = ap.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="grn-bench-view-"))
    work.mkdir(parents=True, exist_ok=True)
    ds = work / "p20"
    g = [sys.executable, "-m", "grnfactory"]
    if not (ds / "labels" / "panda").is_dir():
        subprocess.run(
            g
            + ["generate", "--recipe", "panda-3d-20", "--out", str(ds), "--split", "test", "--scenes", "1", "--quiet"],
            check=True,
        )
        subprocess.run(g + ["annotate", str(ds), "--robot", "panda", "--workers", "1", "-q"], check=True)
    page = work / "p20.html"
    subprocess.run(g + ["view", str(ds), "--scene", "scene_0", "--out", str(page)], check=True)
    base = baseline_page(work / "baseline.html")
    b = render_ms(base, args.repeat, args.wait)
    v = render_ms(page, args.repeat, args.wait)
    mb, vb = statistics.median(b), statistics.median(v)
    print(f"panda-3d-20 page: {page.stat().st_size / 1e6:.2f} MB (baseline page {base.stat().st_size / 1e6:.2f} MB)")
    print(
        f"render (ms since navigation start, median of {args.repeat}): viewer {vb:.0f}, baseline {mb:.0f}, "
        f"ratio {vb / mb:.2f}, viewer minus baseline {vb - mb:.0f}"
    )
    print(f"runs: viewer {v}, baseline {b}")


if __name__ == "__main__":
    main()
