"""``dftwin monitor opc.tcp://HOST:PORT``: the EDS as an OPC UA client of an engine.

Subscribes to the nodes of a tag map (:func:`dftwin.live.nodes.load_tag_map`), runs
:class:`dftwin.eds.EngineDiagnostics` at each new engine time the server publishes, and
writes ``events.jsonl`` and ``summary.json`` like ``dftwin simulate --out``.

Rules of the live loop:

* A value with a Bad status code reaches the EDS as NaN (the EDS classifies missing readings).
* No heartbeat change for ``stale_timeout`` [s, wall clock]: every value is stale; the EDS
  neither judges nor writes until fresh data come (an event says when data went stale and when
  they came back).
* A lost connection: reconnect every ``reconnect_delay`` s and subscribe again; the EDS state
  is kept (its references and correction factors stay in force on the plant).
* ``closed_loop``: the correction factors the EDS holds and the waste-gate opening it imposes
  are written to the nodes the tag map names (``[writes]``), only when they change, and only
  from a fresh cycle; every write is an event (``kind = "write"``).
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import os
import statistics
from collections import deque
import time as _time
from datetime import datetime, timezone
from pathlib import Path

from ..signals import CONDITIONS
from ..uds.simulation import imposition_changes
from .nodes import TagMap

log = logging.getLogger("dftwin.live.monitor")

EWG = "waste_gate_valve"
_UNKNOWN = -1.0  # what the plant's imposed-EWG node holds is not known: write the next value whatever it is


class _Handler:
    def __init__(self, mon: "Monitor") -> None:
        self.mon = mon

    def datachange_notification(self, node, val, data):
        self.mon._on_value(node, val, data.monitored_item.Value)

    def event_notification(self, event):
        self.mon._on_event(event)

    def status_change_notification(self, status):
        self.mon._lost = True


class Monitor:
    """Live EDS on an OPC UA server.

    Parameters
    ----------
    url : str
        ``opc.tcp://host:port``.
    tagmap : TagMap
        Which nodes to read and write.
    model : object
        The DD reference model (``dftwin.ddmodel.default.load_default_model()``).
    out_dir : path, optional
        Where events.jsonl and summary.json go (nothing written when None).
    closed_loop : bool
        Write the corrections back (off unless asked for).
    user, password : str, optional
        Credentials for the writes (the server refuses anonymous writes).
    action_interval : float, optional
        EDS minimum time between corrective actions [s] (the EDS default when None).
    duration : float, optional
        Stop at this engine time [s]; None: until :meth:`stop`.
    max_wall : float, optional
        Stop after this wall-clock time [s] whatever happens (a bound for tests and scripts).
    reconnect_delay : float
        Wait between two connection attempts [s].
    security : dict, optional
        The secure channel and certificate identity (:func:`dftwin.live.security.secure_client`):
        ``security`` = (policy, mode) or None, ``certificate``, ``private_key`` (the client's
        application certificate; self-signed when absent), ``server_certificate`` (pinned),
        ``user_certificate``, ``user_key`` (an X509 user identity instead of user + password).
    publish : dict, optional
        Publish the verdicts (:class:`dftwin.live.publish.VerdictPublisher`): ``url`` of the
        monitor's own OPC UA server and its security keys (``security``, ``users``,
        ``certificate``, ``private_key``).
    """

    def __init__(self, url: str, tagmap: TagMap, model, out_dir=None, *, closed_loop: bool = False,
                 user: str | None = None, password: str | None = None, action_interval: float | None = None,
                 duration: float | None = None, max_wall: float | None = None, reconnect_delay: float = 1.0,
                 publishing_interval: float = 0.05, web: tuple[str, int] | None = None,
                 security: dict | None = None, publish: dict | None = None) -> None:
        from ..eds import EngineDiagnostics

        if not url.startswith("opc.tcp://"):
            raise ValueError(f"monitor: server address {url!r} must start with opc.tcp://")
        self.url, self.map = url, tagmap
        opts = {"load_exponent": tagmap.load_exponent}
        if action_interval is not None:
            opts["action_interval"] = action_interval
        self._eds_opts = opts
        self.eds = EngineDiagnostics(model, **opts)
        self.earlier: list[dict] = []
        self.closed_loop, self.user, self.password = closed_loop, user, password
        self.security_options = dict(security or {})
        self.channel: str | None = None
        self.duration, self.max_wall, self.reconnect_delay = duration, max_wall, reconnect_delay
        self.publishing_interval = publishing_interval
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.values: dict[str, tuple[object, object, object]] = {}
        self._keys: dict[object, str] = {}
        self.events: list[dict] = []
        self.alarms: list[dict] = []
        self.writes: list[dict] = []
        self.imposed_log: list[dict] = []
        self.cycles = 0
        self.stale = True
        self.stale_periods = 0
        self.reconnects = 0
        self.latencies: deque = deque(maxlen=200_000)  # [s], the last 200 000 EDS cycles (5.5 h at 10 Hz)
        #: (engine time [s], server publish [s since the epoch], end of the EDS cycle [s since the epoch]), recent cycles
        self.stamps: deque = deque(maxlen=20000)
        self.engine_time = math.nan
        self._last_t = -math.inf
        self._last_beat_wall = -math.inf
        self._written_cf: dict[str, float] = {}
        self._written_ewg: float | None = math.nan  # nothing imposed on the plant at the start
        self._imposed_last: dict[str, float] = {}
        self._stop = asyncio.Event()
        self._lost = False
        self._pending_writes: list[tuple[str, float, str]] = []
        self._events_file = None
        self.connected = asyncio.Event()
        self.publisher = None
        if publish is not None:
            from .publish import VerdictServer

            self.publisher = VerdictServer(self, publish["url"], publish.get("security", ("None", "Basic256Sha256,Sign",
                                                                                          "Basic256Sha256,SignAndEncrypt")),
                                           publish.get("certificate"), publish.get("private_key"))
        self.plant_writer = None
        if tagmap.publish:
            from .publish import PlantWriter

            self.plant_writer = PlantWriter(tagmap.publish)
        self.console = None
        if web is not None:
            from .web import Console

            self.console = Console(self, web[0], web[1])

    def stop(self) -> None:
        self._stop.set()

    # ------------------------------------------------------------------ records
    def _record(self, ev: dict) -> None:
        self.events.append(ev)
        if self._events_file is not None:
            from ..uds.recorder import round_times, to_jsonable

            self._events_file.write(json.dumps(round_times(to_jsonable(ev)), allow_nan=False) + "\n")
            self._events_file.flush()

    def _note(self, kind: str, severity: str, message: str, **extra) -> None:
        t = self.engine_time if math.isfinite(self.engine_time) else None
        self._record({"time": t, "source": "MONITOR", "kind": kind, "signal": extra.pop("signal", None),
                      "severity": severity, "message": message, "wall_time": datetime.now(timezone.utc).isoformat(), **extra})

    # ------------------------------------------------------------------ subscription callbacks
    def _on_value(self, node, val, dv) -> None:
        key = self._keys.get(node.nodeid)
        if key is None:
            return
        self.values[key] = (val, dv.StatusCode, dv.SourceTimestamp)
        if key == "clock:heartbeat":
            self._last_beat_wall = _time.monotonic()
        elif key == "clock:time":
            # after the rest of this publish response is stored
            asyncio.get_running_loop().call_soon(self._cycle)

    def _on_event(self, event) -> None:
        f = event.get_event_props_as_fields_dict()
        msg = f.get("Message")
        ev = {"time": _num(f.get("EngineTime")), "source": str(_plain(f.get("Origin")) or "SERVER"), "kind": str(_plain(f.get("Kind"))),
              "signal": _plain(f.get("Signal")) or None, "severity": _severity(_plain(f.get("Severity"))),
              "message": getattr(_plain(msg), "Text", str(_plain(msg))), "via": "opcua_event"}
        self._record(ev)
        if ev["source"] == "AMS" and ev["kind"] == "alarm":
            self.alarms.append({"time": ev["time"], "signal": ev["signal"], "message": ev["message"]})

    # ------------------------------------------------------------------ one EDS cycle
    def _value(self, key: str) -> float:
        v = self.values.get(key)
        if v is None:
            return math.nan
        val, status, _ = v
        if status is not None and not status.is_good() and status.is_bad():
            return math.nan
        try:
            return float(val)
        except (TypeError, ValueError):
            return math.nan

    def _fresh(self) -> bool:
        return (_time.monotonic() - self._last_beat_wall) <= self.map.stale_timeout and not self._lost

    def _cycle(self) -> None:
        t = self._value("clock:time")
        if not self._fresh() or not math.isfinite(t):
            return  # never act on stale data
        if t < self._last_t - 1.0:
            self._restart(t)
        if t <= self._last_t + 1e-9:
            return
        self._last_t = t
        self.engine_time = t
        readings = {k: self._value(f"reading:{k}") for k in self.map.readings}
        conds = {k: self._value(f"condition:{k}") for k in self.map.conditions}
        for k in CONDITIONS:
            conds.setdefault(k, math.nan)
        acts = {}
        for a in self.map.actuators:
            c, p = self._value(f"act_cmd:{a}"), self._value(f"act_pos:{a}")
            if math.isfinite(c) and math.isfinite(p):
                acts[a] = (c, p)
        for ev in self.eds.update(t, readings, conds, acts):
            self._record(ev)
        self.cycles += 1
        if self.console is not None:
            self.console.sample()
        stamp = self.values.get("clock:time", (None, None, None))[2]
        if stamp is not None:
            if stamp.tzinfo is None:
                stamp = stamp.replace(tzinfo=timezone.utc)
            now = datetime.now(timezone.utc)
            self.latencies.append((now - stamp).total_seconds())
            self.stamps.append((t, stamp.timestamp(), now.timestamp()))
        if self.eds.imposed != self._imposed_last:
            self.imposed_log += imposition_changes(t, self._imposed_last, self.eds.imposed)
            self._imposed_last = dict(self.eds.imposed)
        if self.closed_loop:
            self._plan_writes(t)

    def _restart(self, t: float) -> None:
        """Engine time went back: the server was restarted (a new run, correction factors 1 there).
        The EDS starts afresh; what it found before stays in the summary (``earlier_runs``)."""
        from ..eds import EngineDiagnostics

        self.earlier.append({"until": self._last_t, "detections": list(self.eds.detections),
                             "corrections": list(self.eds.corrections), "messages": list(self.eds.messages)})
        self._note("server_restarted", "warning", f"engine time went back from {self._last_t:.2f} s to {t:.2f} s: server "
                                                  "restarted; the EDS starts afresh")
        self._pending_writes.clear()  # computed for the engine before the restart
        self.eds = EngineDiagnostics(self.eds.model, **self._eds_opts)
        self._last_t = -math.inf
        self._written_cf, self._written_ewg, self._imposed_last = {}, math.nan, {}

    def _drop_pending(self, why: str) -> None:
        """Writes planned but not sent when the connection went: dropped (planned again from the next
        fresh cycle if still wanted), never sent late on data that may have changed."""
        if not self._pending_writes:
            return
        for nid, val, what in self._pending_writes:
            self._note("write_dropped", "warning", f"closed loop: {what} = {val:.6g} to {nid} not written ({why})", node=nid)
        dropped = {nid for nid, _, _ in self._pending_writes}
        self._pending_writes.clear()
        self._written_cf = {s: f for s, f in self._written_cf.items() if self.map.correction_factor.get(s) not in dropped}
        if self.map.ewg_imposed in dropped:
            self._written_ewg = _UNKNOWN

    def _plan_writes(self, t: float) -> None:
        for s, f in self.eds.correction_factors.items():
            nid = self.map.correction_factor.get(s)
            if nid is not None and self._written_cf.get(s) != f:
                self._written_cf[s] = f
                self._pending_writes.append((nid, float(f), f"correction factor {s}"))
        if self.map.ewg_imposed is not None:
            pos = self.eds.imposed.get(EWG)
            want = math.nan if pos is None else float(pos)
            if not _same(want, self._written_ewg):
                self._written_ewg = want
                self._pending_writes.append((self.map.ewg_imposed, want, "imposed waste-gate opening"))

    async def _do_writes(self, client, ua, idx) -> None:
        while self._pending_writes:
            nid, val, what = self._pending_writes.pop(0)
            node = client.get_node(_node_id(ua, nid, idx))
            try:
                await node.write_value(ua.DataValue(ua.Variant(val, ua.VariantType.Double)))
                ok, err = True, None
            except Exception as exc:  # refused (no rights, bad value): logged, not retried
                ok, err = False, f"{type(exc).__name__}: {exc}"
            rec = {"time": self.engine_time, "node": nid, "value": None if math.isnan(val) else val, "what": what, "ok": ok}
            self.writes.append(rec)
            self._note("write", "info" if ok else "warning",
                       f"closed loop: wrote {what} = {val:.6g} to {nid}" + ("" if ok else f" (refused: {err})"), node=nid,
                       value=rec["value"], ok=ok)

    # ------------------------------------------------------------------ the connection
    async def _session(self, ua, Client) -> None:
        from .security import secure_client

        client = Client(self.url, timeout=4.0)
        sec = self.security_options
        await secure_client(client, security=sec.get("security"), certificate=sec.get("certificate"),
                            private_key=sec.get("private_key"), server_certificate=sec.get("server_certificate"),
                            user=self.user, password=self.password, user_certificate=sec.get("user_certificate"),
                            user_key=sec.get("user_key"))
        async with client:
            self._lost = False
            pol = client.security_policy
            self.channel = "None" if pol.Mode == ua.MessageSecurityMode.None_ else f"{pol.URI.rsplit('#', 1)[-1]},{pol.Mode.name}"
            idx = await client.get_namespace_index(self.map.namespace)
            nodes = {k: client.get_node(_node_id(ua, nid, idx)) for k, nid in self.map.all_read_nodes().items()}
            self._keys = {n.nodeid: k for k, n in nodes.items()}
            sub = await client.create_subscription(self.publishing_interval * 1000.0, _Handler(self))
            await sub.subscribe_data_change(list(nodes.values()), queuesize=1)
            if self.map.events:
                try:
                    etype = ua.ObjectIds.BaseEventType
                    if self.map.event_type:  # a custom type's fields (Kind, Signal ...) need its select clauses
                        etype = await client.nodes.base_event_type.get_child([f"{idx}:{self.map.event_type}"])
                    await sub.subscribe_events(client.get_node(_node_id(ua, self.map.events, idx)), etype)
                except Exception as exc:  # a plant without events: monitor anyway
                    self._note("notice", "info", f"no events from {self.map.events}: {exc}")
            self.connected.set()
            while not self._stop.is_set():
                await asyncio.sleep(0.05)
                fresh = self._fresh()
                if self._pending_writes:
                    if fresh:
                        await self._do_writes(client, ua, idx)
                    else:
                        self._drop_pending("data stale")
                if fresh and self.stale:
                    self.stale = False
                    self._note("data_fresh", "info", "data fresh: the EDS judges")
                elif not fresh and not self.stale:
                    self.stale = True
                    self.stale_periods += 1
                    self._note("data_stale", "warning", f"no heartbeat for {self.map.stale_timeout:g} s: data stale, "
                                                        "the EDS neither judges nor writes")
                if fresh and self.plant_writer is not None and self.cycles:
                    for nid, err in await self.plant_writer.write(self, client, ua, lambda n: _node_id(ua, n, idx)):
                        self._note("publish_refused", "warning", f"verdict node {nid} not written: {err}", node=nid)
                if self._lost:
                    raise ConnectionError("subscription lost")
                if self._done():
                    break
                if not fresh:
                    await client.check_connection()

    def _done(self) -> bool:
        if self.duration is not None and math.isfinite(self.engine_time) and self.engine_time >= self.duration - 1e-9:
            return True
        return self.max_wall is not None and _time.monotonic() - self._wall0 > self.max_wall

    async def run(self) -> dict:
        """Monitor until the duration, :meth:`stop` or ``max_wall``; returns the summary."""
        from asyncua import Client, ua

        logging.getLogger("asyncua").setLevel(logging.ERROR)
        self._wall0 = _time.monotonic()
        cpu0 = _time.process_time()
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self._events_file = open(self.out_dir / "events.jsonl", "w", encoding="utf-8")  # noqa: SIM115
        reason = "completed"
        if self.console is not None:
            await self.console.start()
        if self.publisher is not None:
            # up before the plant connection (its standard address space takes a few seconds of CPU to build:
            # done while the EDS is not yet judging)
            await self.publisher.start()
        try:
            first = True
            while not self._stop.is_set() and not self._done():
                try:
                    await self._session(ua, Client)
                    if self._done() or self._stop.is_set():
                        break
                except (OSError, ConnectionError, asyncio.TimeoutError, TimeoutError, Exception) as exc:  # noqa: B014
                    if not self.stale:
                        self.stale = True
                        self.stale_periods += 1
                    self._note("connection_lost" if not first else "connect_failed", "warning",
                               f"{self.url}: {type(exc).__name__}: {exc}; reconnecting in {self.reconnect_delay:g} s")
                    self.connected.clear()
                    self._drop_pending("connection lost")
                    self.reconnects += 1
                    await asyncio.sleep(self.reconnect_delay)
                first = False
        except asyncio.CancelledError:
            reason = "interrupted"
        finally:
            if self.console is not None:
                await self.console.stop()
            if self.publisher is not None:
                await self.publisher.stop()
        wall = _time.monotonic() - self._wall0
        cpu = _time.process_time() - cpu0
        summary = self.summary(reason, wall, cpu)
        if self._events_file is not None:
            self._events_file.close()
            from ..uds.recorder import round_times, to_jsonable

            tmp = self.out_dir / ".summary.json.tmp"
            tmp.write_text(json.dumps(round_times(to_jsonable(summary)), indent=2, allow_nan=False) + "\n")
            os.replace(tmp, self.out_dir / "summary.json")
        return summary

    def summary(self, reason: str, wall: float, cpu: float) -> dict:
        """The summary.json of a monitored run (the keys of ``dftwin simulate`` where they apply)."""
        lat = sorted(self.latencies)
        return {
            "completed": reason == "completed", "reason": reason, "source": self.url, "tagmap": self.map.name,
            "detections": list(self.eds.detections), "corrections": list(self.eds.corrections),
            "messages": list(self.eds.messages), "correction_factors": dict(self.eds.correction_factors),
            "final_reference": dict(self.eds.reference), "imposed": list(self.imposed_log), "alarms": list(self.alarms),
            "earlier_runs": list(self.earlier),
            "live": {
                "closed_loop": self.closed_loop, "channel": self.channel, "eds_cycles": self.cycles, "engine_time_end": self.engine_time,
                "stale_periods": self.stale_periods, "reconnects": self.reconnects, "writes": list(self.writes),
                "published_on": self.publisher.url if self.publisher is not None else None,
                "plant_verdict_writes": self.plant_writer.writes if self.plant_writer is not None else 0,
                "wall_time_s": wall, "cpu_s": cpu, "cpu_fraction_of_one_core": cpu / wall if wall > 0 else None,
                "latency_s": {"median": statistics.median(lat), "p95": lat[int(0.95 * (len(lat) - 1))], "max": lat[-1],
                              "n": len(lat), "what": "server publish (source timestamp of the engine-time node) to the end "
                                                     "of the EDS cycle in monitor, wall clock, one machine"} if lat else None,
            },
        }


def _node_id(ua, nid: str, idx: int):
    if nid.startswith("ns=") or nid.startswith("i=") or nid.startswith("s="):
        return ua.NodeId.from_string(nid)
    return ua.NodeId(nid, idx)


def _plain(v):
    return getattr(v, "Value", v) if v.__class__.__name__ == "Variant" else v


def _num(v) -> float | None:
    try:
        x = float(_plain(v))
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _severity(v) -> str:
    try:
        s = int(v)
    except (TypeError, ValueError):
        return "info"
    return "shutdown" if s >= 1000 else "alarm" if s >= 700 else "warning" if s >= 500 else "info"


def _same(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is b
    return (math.isnan(a) and math.isnan(b)) or a == b


def monitor(url: str, tagmap: TagMap, model, out_dir=None, **kw) -> dict:
    """Run :class:`Monitor` to its end (blocking); returns the summary."""
    return asyncio.run(Monitor(url, tagmap, model, out_dir, **kw).run())
