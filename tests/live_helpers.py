"""Shared pieces of the live tests: a free loopback port, an engine server started and stopped
in the test's own event loop, and certificates kept out of the user's config directory."""

from __future__ import annotations

import asyncio
import socket

import pytest


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def config_dir(tmp_path, monkeypatch):
    """Certificates made on first use go to a temporary config directory, not the user's."""
    monkeypatch.setenv("DFTWIN_CONFIG", str(tmp_path / "config"))
    return tmp_path / "config"


async def start_server(scenario, port: int, **options):
    """Start ``serve-engine`` for ``scenario`` on ``port`` (``ServeOptions`` fields as keywords);
    returns ``(server, task)`` once it listens (a server that fails to start raises here)."""
    from dftwin.live.engine import LiveEngine
    from dftwin.live.server import EngineServer, ServeOptions

    srv = EngineServer(LiveEngine(scenario), ServeOptions(port=port, **options))
    task = asyncio.create_task(srv.run())
    ready = asyncio.create_task(srv.ready.wait())
    await asyncio.wait([task, ready], timeout=30, return_when=asyncio.FIRST_COMPLETED)
    if task.done():
        ready.cancel()
        task.result()
    assert srv.ready.is_set(), "the engine server did not start within 30 s"
    return srv, task


async def stop_server(srv, task) -> None:
    """Stop a server from :func:`start_server` and wait for it (10 s at most)."""
    srv.stop()
    await asyncio.wait_for(task, 10)
