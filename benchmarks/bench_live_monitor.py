"""Live costs of `dftwin monitor`: CPU per engine at 10 Hz EDS cycles, engines per monitor, latency.

Engines: `serve-engine` processes (case U-1's operating point without its faults, real time,
time factor 1, a publish every 0.1 s of engine time) on free 127.0.0.1 ports. Monitors: one
Python process (this one) following N engines in one asyncio loop, its CPU time
(time.process_time) its own. Prints per N: EDS cycle rate per engine, monitor CPU [% of one
core], latency server publish (source timestamp of the engine-time node) -> end of the EDS cycle.

`--browser`: one engine with `monitor --web` and a real Chromium (Playwright) on the console:
latency server publish of an engine time -> the first page draw showing it (the page polls
/state every 0.25 s, so this includes the wait for the next poll). A sensor change waits up to
one publish period (0.1 s of engine time) before the server publishes it; that is added as its
mean (50 ms) and maximum (100 ms).

    python benchmarks/bench_live_monitor.py [--seconds 30] [--engines 1,2] [--faulty] [--browser]

Engines per monitor: one core / (CPU per EDS cycle x 10 Hz), from the measured CPU per cycle
(the engine servers run on the same machine and limit how many can be run at once here).
`--faulty` measures the cost while the EDS judges a fault episode (U-2, 62 s: all hypotheses
fitted every cycle), the expensive case.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import shutil
import socket
import statistics
import subprocess
import sys
import time


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _servers(n: int, case: str) -> tuple[list[int], list[subprocess.Popen]]:
    ports = [_free_port() for _ in range(n)]
    scenario = "dataclasses.replace(case_scenario('U-1'), faults=())" if case == "healthy" else f"case_scenario({case!r})"
    code = ("import dataclasses, sys; from dftwin.cases import case_scenario; "
            "from dftwin.live.server import ServeOptions, serve_engine; "
            f"sc = {scenario}; "
            "serve_engine(sc, ServeOptions(port=int(sys.argv[1]), time_factor=1.0, security=('None',)))")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(p)], stderr=subprocess.DEVNULL) for p in ports]
    return ports, procs


def _pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * (len(xs) - 1)))]


def follow(n: int, seconds: float, model, web: bool = False, case: str = "healthy"):
    from dftwin.live.client import Monitor
    from dftwin.live.nodes import load_tag_map

    ports, procs = _servers(n, case)
    try:
        time.sleep(6.0 + 0.5 * n)  # server start (standard address space, warm-start table)
        wport = _free_port()
        mons = [Monitor(f"opc.tcp://127.0.0.1:{p}", load_tag_map(), model, None, max_wall=seconds + 60.0,
                        reconnect_delay=0.5, web=("127.0.0.1", wport) if web and i == 0 else None)
                for i, p in enumerate(ports)]
        shown = []

        async def go():
            tasks = [asyncio.create_task(m.run()) for m in mons]
            await asyncio.wait_for(asyncio.gather(*(m.connected.wait() for m in mons)), 180)
            await asyncio.sleep(2.0)  # subscriptions settled
            c0, w0 = time.process_time(), time.monotonic()
            k0 = [m.cycles for m in mons]
            if web:
                shown.extend(await _browser(wport, seconds))
            else:
                await asyncio.sleep(seconds)
            cpu, wall = time.process_time() - c0, time.monotonic() - w0
            k1 = [m.cycles for m in mons]
            for m in mons:
                m.stop()
            await asyncio.gather(*tasks)
            return cpu, wall, [b - a for a, b in zip(k0, k1)]

        cpu, wall, cycles = asyncio.run(go())
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(10)
    lat = [x for m in mons for x in list(m.latencies)[-int(10 * seconds):]]
    out = {"n": n, "cpu": cpu / wall, "rate": [c / wall for c in cycles], "lat": lat, "cpu_per_cycle": cpu / max(1, sum(cycles))}
    if web:
        # each published engine time -> the first page draw that shows it (or a later time)
        draws = [(t, ms / 1000.0) for t, ms in shown if t is not None]
        page, j = [], 0
        for t, pub, _ in mons[0].stamps:
            if not draws or t <= draws[0][0]:
                continue
            while j < len(draws) and draws[j][0] < t - 1e-6:
                j += 1
            if j == len(draws):
                break
            page.append(draws[j][1] - pub)
        out["page"] = page
    return out


async def _browser(wport: int, seconds: float):
    from playwright.async_api import async_playwright

    exe = os.environ.get("DFTWIN_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    args = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync"]
    async with async_playwright() as pw:
        b = await pw.chromium.launch(executable_path=exe, args=args)
        page = await b.new_page()
        await page.goto(f"http://127.0.0.1:{wport}/")
        await asyncio.sleep(seconds)
        shown = await page.evaluate("window._shown")
        await b.close()
    return shown[2:]  # the first polls load the page


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=30.0, help="measured wall time per run [s] (real time)")
    ap.add_argument("--engines", default="1,2", help="numbers of engines one monitor process follows")
    ap.add_argument("--faulty", action="store_true", help="also: one engine running case U-2 (a fault episode judged)")
    ap.add_argument("--browser", action="store_true", help="also: publish -> console page latency in Chromium")
    a = ap.parse_args()
    from dftwin.ddmodel.default import load_default_model

    model = load_default_model()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the start")
    runs = [(int(x), "healthy") for x in a.engines.split(",")] + ([(1, "U-2")] if a.faulty else [])
    for n, case in runs:
        r = follow(n, a.seconds if case == "healthy" else 62.0, model, case=case)
        lat = r["lat"]
        per = r["cpu_per_cycle"]
        print(f"{n} engine(s) ({case}): monitor CPU {100 * r['cpu']:.1f} % of one core; {1e3 * per:.2f} ms per EDS cycle "
              f"= {100 * per * 10:.1f} % of one core per engine at 10 Hz -> {1.0 / (per * 10):.0f} engines per core; "
              f"EDS cycles {min(r['rate']):.2f} .. {max(r['rate']):.2f} Hz per engine; publish -> verdict latency "
              f"median {1e3 * statistics.median(lat):.0f} ms, p95 {1e3 * _pct(lat, 0.95):.0f} ms, max {1e3 * max(lat):.0f} ms "
              f"(n = {len(lat)})")
        if min(r["rate"]) < 9.5:
            print("   (the engine servers could not keep real time on this machine: fewer publishes, not a monitor limit)")
    if a.browser:
        r = follow(1, a.seconds, model, web=True)
        pg = r["page"]
        print(f"console in Chromium, 1 engine: publish -> page drawn median {1e3 * statistics.median(pg):.0f} ms, "
              f"p95 {1e3 * _pct(pg, 0.95):.0f} ms, max {1e3 * max(pg):.0f} ms (n = {len(pg)}, page polls every 0.25 s); "
              f"sensor change -> page: + 50 ms mean, 100 ms max waiting for the next publish")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
