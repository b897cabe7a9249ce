"""``dftwin serve-engine --web``: the served engine's own console (a read-only monitor in the same process).

Bounded: the engine stops at its duration, every wait has a timeout.
"""

from __future__ import annotations

import asyncio
import json

import pytest

pytest.importorskip("asyncua", reason="the optional extra 'live' (asyncua) is not installed")

from dftwin.cases import case_scenario  # noqa: E402
from dftwin.cli import main  # noqa: E402
from dftwin.live.engine import LiveEngine  # noqa: E402
from dftwin.live.server import EngineServer, ServeOptions, serve_with_console  # noqa: E402
from live_helpers import config_dir, free_port  # noqa: E402, F401 (config_dir: a fixture)


pytestmark = pytest.mark.usefixtures("config_dir")
_free_port = free_port


async def _get(port: int, path: str) -> dict:
    r, w = await asyncio.wait_for(asyncio.open_connection("127.0.0.1", port), 5)
    w.write(f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n".encode())
    await w.drain()
    raw = await asyncio.wait_for(r.read(), 5)
    w.close()
    head, _, body = raw.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 200"), head[:80]
    return json.loads(body)


def test_serve_engine_console_shows_the_served_engine_judged_by_the_eds():
    async def go():
        port, web = _free_port(), _free_port()
        opts = ServeOptions(port=port, time_factor=4.0, duration=40.0)
        srv = EngineServer(LiveEngine(case_scenario("U-2")), opts)
        task = asyncio.create_task(serve_with_console(srv, opts, ("127.0.0.1", web)))
        states = []
        for _ in range(120):  # <= 30 s of wall time
            await asyncio.sleep(0.25)
            if task.done():
                break
            try:
                states.append(await _get(web, "/state"))
            except (OSError, asyncio.TimeoutError):
                continue  # the console is not up yet
            if states[-1]["time"] is not None and states[-1]["time"] > 30.0:
                break
        srv.stop()
        mon = await asyncio.wait_for(task, 20)
        return states, mon

    states, mon = asyncio.run(go())
    assert states, "the console never answered"
    last = states[-1]
    assert last["cycles"] > 50 and not last["stale"]
    speed = last["trends"]["engine_speed"]
    assert speed["unit"] == "rpm" and len([v for v in speed["value"] if v is not None]) > 10
    # U-2: the speed sensor reads 5 % high from 10 s; by 30 s the EDS has judged it (paper: CF at 25 s)
    assert "engine_speed" in last["correction_factors"] or any(
        d["verdict"] not in ("", "normal") for d in last["sensors"].values())
    assert mon is not None and mon.writes == []  # read-only: the console never writes to the plant


def test_serve_engine_bad_web_address_is_a_one_line_error(capsys):
    assert main(["serve-engine", "--web", "localhost:99999", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--web" in err[0] and "65535" in err[0]
