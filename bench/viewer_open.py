"""Size and open time of viewer pages in headless chromium (docs/viewer.md, "Sizes").

    python bench/viewer_open.py out/p1_tricycle/viewer.html \
        out/p3_reverse_noisy_steering_sweep/viewer.html [--repeat 5] [--json FILE]

For each page: its size, and the time from navigation start to the page's ``wmrsim.ready``
(every plot drawn, a run's robot at frame 0; ``performance.now()`` in the page, so the
browser's own start-up is not counted), and to the first paint (``timing.preview_ms``: the
paths drawn by the preview, before plotly is compiled): "cold", the first load in a fresh
browser and profile (median and best of ``--repeat`` fresh browsers), and "warm", further
loads in one of them (median and best of ``--repeat``); with each, the median time to
``timing.shown_ms`` (a sweep's paths and final positions drawn, the top of the page). For
cold loads also the CPU seconds the browser's processes spent on the load (all threads; less
sensitive than wall time to other work on the machine, read from /proc: Linux only). Also
the same for a page holding only plotly's JavaScript, the floor every page pays. Needs
selenium, /usr/bin/chromium and /usr/bin/chromedriver (``make browser``).

``--screenshot PNG [--at 0.6] [--size 1280x820]`` instead saves a screenshot of the first
page with the robot at that fraction of the run (how docs/img/viewer.png was taken).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1400,1000")


def _driver(profile: str):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    o = webdriver.ChromeOptions()
    o.binary_location = "/usr/bin/chromium"
    for f in FLAGS:
        o.add_argument(f)
    o.add_argument(f"--user-data-dir={profile}")
    o.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)


def _proc_table() -> dict:
    """pid → (ppid, CPU seconds user + system) of every process, from /proc (Linux)."""
    tck = os.sysconf("SC_CLK_TCK")
    out = {}
    for e in os.listdir("/proc"):
        if not e.isdigit():
            continue
        try:
            with open(f"/proc/{e}/stat") as f:
                st = f.read()
        except OSError:
            continue
        rest = st[st.rindex(")") + 2:].split()
        out[int(e)] = (int(rest[1]), (int(rest[11]) + int(rest[12])) / tck)
    return out


def browser_cpu(d) -> float:
    """CPU seconds used so far by the browser's processes (every descendant of the driver's
    chromedriver), ended processes not counted."""
    tab = _proc_table()
    kids: dict[int, list[int]] = {}
    for pid, (ppid, _) in tab.items():
        kids.setdefault(ppid, []).append(pid)
    todo, total = [d.service.process.pid], 0.0
    while todo:
        pid = todo.pop()
        for k in kids.get(pid, ()):
            total += tab[k][1]
            todo.append(k)
    return total


def _load(d, path: Path) -> float:
    d.get(path.resolve().as_uri())
    t0 = time.monotonic()
    while not d.execute_script("return !!(window.wmrsim && window.wmrsim.ready)"):
        if time.monotonic() - t0 > 60:
            raise RuntimeError(f"{path}: not ready after 60 s")
        time.sleep(0.01)
    errs = [e for e in d.get_log("browser") if e.get("level") == "SEVERE"]
    if errs:
        raise RuntimeError(f"{path}: console errors {errs}")
    tm = d.execute_script("return wmrsim.timing")
    first = tm.get("preview_ms", tm.get("shown_ms", tm["ready_ms"]))
    return tm["ready_ms"] / 1e3, tm.get("shown_ms", tm["ready_ms"]) / 1e3, first / 1e3


def measure(pages, repeat: int = 5) -> dict:
    """``{page: {"bytes", "cold_s", "warm_median_s", "warm_best_s"}}`` (module docstring)."""
    import plotly.offline as po

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        floor = Path(tmp) / "plotly_only.html"
        floor.write_text("<!DOCTYPE html><html><head><script>" + po.get_plotlyjs()
                         + "</script></head><body><script>window.wmrsim = {ready: true, "
                         "timing: {ready_ms: performance.now()}};</script></body></html>")
        for p in [floor, *map(Path, pages)]:
            colds, both = [], []
            for k in range(repeat):          # a fresh browser (and profile) for each cold load
                d = _driver(tempfile.mkdtemp(dir=tmp))
                try:
                    d.get("about:blank")
                    c0 = browser_cpu(d)
                    colds.append(_load(d, p) + (browser_cpu(d) - c0,))
                    if k == 0:
                        both = [_load(d, p) for _ in range(repeat)]
                finally:
                    d.quit()
            cold_shown = statistics.median(c[1] for c in colds)
            cold_first = statistics.median(c[2] for c in colds)
            cold_cpu = statistics.median(c[3] for c in colds)
            colds = [c[0] for c in colds]
            cold = statistics.median(colds)
            warm, shown = [b[0] for b in both], [b[1] for b in both]
            key = "plotly.js only" if p == floor else str(p)
            out[key] = {"bytes": p.stat().st_size, "cold_median_s": round(cold, 3),
                        "cold_best_s": round(min(colds), 3),
                        "cold_shown_median_s": round(cold_shown, 3),
                        "cold_first_paint_median_s": round(cold_first, 3),
                        "cold_cpu_median_s": round(cold_cpu, 3),
                        "warm_median_s": round(statistics.median(warm), 3),
                        "warm_best_s": round(min(warm), 3),
                        "warm_shown_median_s": round(statistics.median(shown), 3)}
            print(f"{key}: {p.stat().st_size / 1e6:.2f} MB, cold median {cold:.2f} s (best "
                  f"{min(colds):.2f} s; top shown {cold_shown:.2f} s; browser CPU "
                  f"{cold_cpu:.2f} s), warm median "
                  f"{statistics.median(warm):.2f} s (best {min(warm):.2f} s; top shown "
                  f"{statistics.median(shown):.2f} s)", file=sys.stderr)
    return out


def screenshot(page: str, png: str, at: float = 0.6, size: str = "1280x820") -> None:
    """Save a PNG of ``page`` with the robot at fraction ``at`` of its frames (PNG-optimised
    with Pillow, palette of 256 colours)."""
    import io

    from PIL import Image

    w, h = (int(v) for v in size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        d = _driver(tmp)
        try:
            d.set_window_size(w, h + 140)
            _load(d, Path(page))
            d.execute_script("wmrsim.setFrame(Math.round(arguments[0] * (wmrsim.frames - 1)))",
                             at)
            time.sleep(0.3)
            img = Image.open(io.BytesIO(d.get_screenshot_as_png())).convert("RGB")
        finally:
            d.quit()
    img.crop((0, 0, min(w, img.width), min(h, img.height))).quantize(256).save(png,
                                                                           optimize=True)
    print(f"{png}: {Path(png).stat().st_size / 1e3:.0f} kB", file=sys.stderr)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pages", nargs="+")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default=None, help="also write the results here")
    ap.add_argument("--screenshot", default=None, metavar="PNG")
    ap.add_argument("--at", type=float, default=0.6)
    ap.add_argument("--size", default="1280x820")
    a = ap.parse_args(argv)
    if a.screenshot:
        screenshot(a.pages[0], a.screenshot, a.at, a.size)
        return 0
    res = measure(a.pages, a.repeat)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
