"""Benchmark of the run viewer in headless Chromium (run with `make bench`, needs Debian's
chromium and the dev dependency playwright): a 100,000-tick run log (the demo run's ticks
repeated, each with its world telemetry; 1.4 simulated hours at 20 Hz) is served, opened until
the page is ready, and scrubbed to 50 ticks at random.

Prints a table and writes ``bench/results/viewer.json``.
"""

from __future__ import annotations

import json
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path

from bt_assembly.viewer.screenshot import CHROMIUM_ARGS
from bt_assembly.viewer.server import ViewerServer

TICKS = 100_000


def synthetic_log(path: Path, ticks: int = TICKS) -> None:
    """A run log of ``ticks`` ticks: a header, ticks that change statuses, feedback, the
    blackboard, events and the load cell, an end record."""
    skeleton = [{"path": "root", "name": "root", "depth": 0, "shape": "sequence_with_memory"}]
    skeleton += [{"path": f"root/n{i}", "name": f"n{i}", "depth": 1, "shape": "behaviour"}
                 for i in range(17)]
    with path.open("w") as out:
        out.write(json.dumps({"type": "header", "format": "bt-assembly-runlog/1", "seed": 0,
                              "tree": {"name": "bench", "tick_period_s": 0.05},
                              "skeleton": skeleton, "blackboard": {"count": 0}}) + "\n")
        rng = random.Random(0)
        for k in range(ticks):
            node = f"root/n{k % 17}"
            record = {"type": "tick", "tick": k, "time_s": round(k * 0.05, 3),
                      "status": "RUNNING",
                      "changed": {node: rng.choice(["RUNNING", "SUCCESS", "FAILURE"])},
                      "feedback": {node: f"step {k}"} if k % 5 == 0 else {},
                      "blackboard": {"count": k, f"key{k % 40}": rng.random()},
                      "events": [{"kind": "slip", "node": node, "message": "slip"}]
                      if k % 5000 == 0 else [],
                      "world": {"time_s": round((k + 1) * 0.05, 3),
                                "load_cell_n": round(5 + rng.gauss(0, 0.05), 4)}}
            out.write(json.dumps(record) + "\n")
        out.write(json.dumps({"type": "end", "outcome": "SUCCESS", "ticks": ticks,
                              "time_s": ticks * 0.05, "faults": 0}) + "\n")


def main() -> int:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    if chromium is None:
        print("no chromium (apt-get install chromium): the viewer benchmark did not run")
        return 1
    with tempfile.TemporaryDirectory() as folder:
        log = Path(folder) / "big.jsonl"
        synthetic_log(log)
        size_mb = log.stat().st_size / 1e6
        start = time.perf_counter()
        server = ViewerServer(log).start()
        served = time.perf_counter() - start
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium,
                                                 args=list(CHROMIUM_ARGS))
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            start = time.perf_counter()
            page.goto(server.url)
            page.wait_for_selector("body[data-ready=true]", timeout=60_000)
            opened = time.perf_counter() - start
            rng = random.Random(1)
            scrubs = []
            for _ in range(50):
                tick = rng.randrange(TICKS)
                start = time.perf_counter()
                page.evaluate(f"window.viewer.show({tick})")
                page.wait_for_selector(f"body[data-tick='{tick}']")
                scrubs.append(time.perf_counter() - start)
            browser.close()
        server.stop()
    scrubs.sort()
    results = {"ticks": TICKS, "log_mb": size_mb, "server_read_s": served,
               "page_ready_s": opened, "scrub_median_ms": 1000 * scrubs[len(scrubs) // 2],
               "scrub_max_ms": 1000 * scrubs[-1]}
    print(f"{'benchmark':44} {'value':>12}")
    print(f"{'run log, 100,000 ticks (MB)':44} {size_mb:12.1f}")
    print(f"{'server reads the log (s)':44} {served:12.2f}")
    print(f"{'page ready in Chromium (s)':44} {opened:12.2f}")
    print(f"{'scrub to a tick, median (ms)':44} {results['scrub_median_ms']:12.1f}")
    print(f"{'scrub to a tick, slowest of 50 (ms)':44} {results['scrub_max_ms']:12.1f}")
    out = Path(__file__).parent / "results" / "viewer.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
