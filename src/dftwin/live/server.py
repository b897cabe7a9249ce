"""``dftwin serve-engine``: the virtual engine as an OPC UA server (asyncua), Modbus TCP mirror.

The loop (:class:`dftwin.live.engine.LiveEngine`) advances in real time times a time factor;
every ``publish_period`` of engine time the readings, the EDS inputs, the conditions, the
actuators and the NE 107 health states are written to their nodes (engineering units, EURange,
a status code per value), the loop's events (AMS alarms, ESS, ECS, FOS) go out as OPC UA events.
Anonymous clients may read and subscribe; writes (load demand, live faults, correction factors,
the imposed waste gate) need a user with a password or a trusted certificate, over the ``None``
or the Basic256Sha256 Sign / SignAndEncrypt endpoints (:mod:`dftwin.live.security`).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time as _time
from datetime import datetime, timezone
from dataclasses import dataclass, field

from ..signals import ACTUATORS, CONDITIONS, SENSORS
from .engine import LiveEngine
from .nodes import EDS_INPUTS, load_node_map, node_id, range_of, unit_of

log = logging.getLogger("dftwin.live.server")

def _ua():
    try:
        import asyncua  # noqa: F401
    except ImportError as exc:  # pragma: no cover - tests skip without the extra
        raise ImportError("dftwin serve-engine needs the optional extra 'live': pip install 'dftwin[live]'") from exc
    from asyncua import Server, ua

    return Server, ua


@dataclass
class ServeOptions:
    """Options of :func:`serve_engine`.

    Attributes
    ----------
    host, port : str, int
        Where the OPC UA server listens (``opc.tcp://host:port``).
    time_factor : float
        Engine seconds per wall-clock second (1: real time).
    publish_period : float
        Engine time between two publishes of the values [s].
    duration : float or None
        Stop after this engine time [s]; None: run until stopped.
    users : dict[str, str]
        User name -> password of the users who may write.
    modbus_port : int or None
        Port of the Modbus TCP mirror (None: no mirror).
    security : tuple of str
        Endpoint kinds offered (:data:`dftwin.live.security.ENDPOINTS`; default all three).
    trusted_certificates : tuple of str
        Client certificate files whose holders may write (X509 user token or channel certificate).
    certificate, private_key : str or None
        The server's certificate and key files (None: a self-signed pair, made on first use).
    """

    host: str = "127.0.0.1"
    port: int = 4840
    time_factor: float = 1.0
    publish_period: float = 0.1
    duration: float | None = None
    users: dict[str, str] = field(default_factory=dict)
    modbus_port: int | None = None
    security: tuple[str, ...] = ("None", "Basic256Sha256,Sign", "Basic256Sha256,SignAndEncrypt")
    trusted_certificates: tuple[str, ...] = ()
    certificate: str | None = None
    private_key: str | None = None


class EngineServer:
    """One :class:`LiveEngine` behind an OPC UA server.

    Use :meth:`run` (a coroutine); :attr:`ready` is set when the server listens and
    :meth:`stop` ends it from another task or thread (``loop.call_soon_threadsafe``).
    """

    def __init__(self, engine: LiveEngine, options: ServeOptions) -> None:
        if not (math.isfinite(options.time_factor) and 0.01 <= options.time_factor <= 100.0):
            raise ValueError(f"time factor {options.time_factor!r}: allowed 0.01 .. 100")
        self.engine = engine
        self.opt = options
        self.map = load_node_map()
        self.ready = asyncio.Event()
        self._stop = asyncio.Event()
        self.nodes: dict[str, object] = {}
        self.inputs: dict[str, tuple[str, object]] = {}
        self._last_input: dict[str, object] = {}
        self.heartbeat = 0
        self.modbus = None
        self.endpoint = f"opc.tcp://{options.host}:{options.port}"

    def stop(self) -> None:
        self._stop.set()

    # ------------------------------------------------------------------ address space
    async def _variable(self, parent, idx, nid: str, name: str, value, unit: str | None = None,
                        rng: tuple[float, float] | None = None, writable: bool = False, description: str = ""):
        _, ua = _ua()
        browse = nid.rsplit(".", 1)[-1] if name is None else name
        var = await parent.add_variable(ua.NodeId(nid, idx), ua.QualifiedName(browse, idx), value)
        if unit is not None:
            eu = ua.EUInformation(NamespaceUri="http://www.opcfoundation.org/UA/units/un/cefact", UnitId=-1,
                                  DisplayName=ua.LocalizedText(unit), Description=ua.LocalizedText(unit))
            await var.add_property(ua.NodeId(nid + ".EngineeringUnits", idx), "EngineeringUnits", eu)
        if rng is not None:
            await var.add_property(ua.NodeId(nid + ".EURange", idx), "EURange", ua.Range(Low=float(rng[0]), High=float(rng[1])))
        if description:
            await var.write_attribute(ua.AttributeIds.Description, ua.DataValue(ua.Variant(ua.LocalizedText(description))))
        if writable:
            await var.set_writable()
        self.nodes[nid] = var
        return var

    async def _build(self, server, idx) -> None:
        _, ua = _ua()
        m, inp = self.map["nodes"], self.map["inputs"]
        eng = self.engine
        objects = server.nodes.objects
        machine = await objects.add_object(ua.NodeId(self.map["server"]["machine"], idx), self.map["server"]["machine"])
        self.machine = machine
        ident = await machine.add_object(ua.NodeId("Engine.Identification", idx), "Identification")
        for k in ("manufacturer", "model"):
            await ident.add_property(ua.NodeId(f"Engine.Identification.{k}", idx), k.capitalize(), self.map["server"][k])
        await self._variable(machine, idx, m["time"], "SimulationTime", 0.0, "s")
        await self._variable(machine, idx, m["heartbeat"], "Heartbeat", ua.Variant(0, ua.VariantType.UInt32))
        status = await machine.add_object(ua.NodeId("Engine.Status", idx), "Status")
        await self._variable(status, idx, m["mode"], "Mode", 2.0, "-", (1.0, 2.0), description="1 diesel, 2 gas")
        await self._variable(status, idx, m["shutdown"], "Shutdown", False)
        await self._variable(status, idx, m["load_applied"], "LoadApplied", 0.0, "%", (0.0, 110.0))
        for group, pattern, names in (("Readings", m["reading"], SENSORS), ("EdsInputs", m["eds_input"], EDS_INPUTS),
                                      ("Conditions", m["condition"], CONDITIONS), ("Health", m["health"], SENSORS),
                                      ("Corrections", m["correction_in_force"], SENSORS)):
            folder = await machine.add_folder(ua.NodeId(f"Engine.{group}", idx), group)
            for n in names:
                if group == "Health":
                    await self._variable(folder, idx, node_id(pattern, n), n, "normal", description="NAMUR NE 107 state")
                elif group == "Corrections":
                    await self._variable(folder, idx, node_id(pattern, n), n, 1.0, "-")
                else:
                    await self._variable(folder, idx, node_id(pattern, n), n, math.nan, unit_of(n), range_of(n))
        acts = await machine.add_folder(ua.NodeId("Engine.Actuators", idx), "Actuators")
        for a in ACTUATORS:
            obj = await acts.add_object(ua.NodeId(f"Engine.Actuators.{a}", idx), a)
            await self._variable(obj, idx, node_id(m["actuator_command"], a), "Command", math.nan, "%", (0.0, 100.0))
            await self._variable(obj, idx, node_id(m["actuator_position"], a), "Position", math.nan, "%", (0.0, 100.0))
        ins = await machine.add_folder(ua.NodeId("Engine.Inputs", idx), "Inputs")
        v = await self._variable(ins, idx, inp["load_demand"], "LoadDemand", float(eng.load_demanded), "%", (0.0, 110.0), True)
        self.inputs[inp["load_demand"]] = ("load", v)
        v = await self._variable(ins, idx, inp["ewg_imposed"], "WasteGateImposed", math.nan, "%", (0.0, 100.0), True,
                                 "imposed waste-gate opening; NaN = released")
        self.inputs[inp["ewg_imposed"]] = ("ewg", v)
        cff = await ins.add_folder(ua.NodeId("Engine.Inputs.CorrectionFactor", idx), "CorrectionFactor")
        flt = await ins.add_folder(ua.NodeId("Engine.Inputs.Faults", idx), "Faults")
        for s in SENSORS:
            v = await self._variable(cff, idx, node_id(inp["correction_factor"], s), s, 1.0, "-", (0.5, 2.0), True)
            self.inputs[node_id(inp["correction_factor"], s)] = ("cf:" + s, v)
            obj = await flt.add_object(ua.NodeId(f"Engine.Inputs.Faults.{s}", idx), s)
            v = await self._variable(obj, idx, node_id(inp["fault_kind"], s), "Kind", "none", None, None, True)
            self.inputs[node_id(inp["fault_kind"], s)] = ("fault_kind:" + s, v)
            v = await self._variable(obj, idx, node_id(inp["fault_value"], s), "Value", 0.0, None, None, True)
            self.inputs[node_id(inp["fault_value"], s)] = ("fault_value:" + s, v)
        for nid, (_, var) in self.inputs.items():
            self._last_input[nid] = await var.read_value()
        await machine.set_event_notifier([ua.EventNotifier.SubscribeToEvents])
        self.event_type = await server.create_custom_event_type(
            idx, "DftwinEngineEventType", ua.ObjectIds.BaseEventType,
            [("Kind", ua.VariantType.String), ("Signal", ua.VariantType.String), ("EngineTime", ua.VariantType.Double),
             ("Origin", ua.VariantType.String)])
        self.events = await server.get_event_generator(self.event_type, machine)

    # ------------------------------------------------------------------ publish
    def _status(self, value: float, rng) -> object:
        _, ua = _ua()
        if not math.isfinite(value):
            return ua.StatusCode(ua.StatusCodes.BadSensorFailure)
        if rng is not None and not (rng[0] <= value <= rng[1]):
            return ua.StatusCode(ua.StatusCodes.UncertainEngineeringUnitsExceeded)
        return ua.StatusCode(ua.StatusCodes.Good)

    async def _put(self, nid: str, value, status=None) -> None:
        _, ua = _ua()
        var = self.nodes[nid]
        if isinstance(value, float):
            dv = ua.DataValue(ua.Variant(value, ua.VariantType.Double), StatusCode=status or self._status(value, None),
                              SourceTimestamp=self._stamp, ServerTimestamp=self._stamp)
        else:
            dv = ua.DataValue(ua.Variant(value), SourceTimestamp=self._stamp, ServerTimestamp=self._stamp)
        await self.server.write_attribute_value(var.nodeid, dv)

    async def _publish(self) -> None:
        _, ua = _ua()
        eng, m = self.engine, self.map["nodes"]
        self._stamp = datetime.now(timezone.utc)
        for s in SENSORS:
            v = float(eng.measured.get(s, math.nan))
            await self._put(node_id(m["reading"], s), v, self._status(v, range_of(s)))
        view = eng.eds_inputs()
        for n in EDS_INPUTS:
            v = float(view.get(n, math.nan))
            await self._put(node_id(m["eds_input"], n), v, self._status(v, range_of(n) if n in SENSORS else None))
        for n, v in eng.conditions().items():
            await self._put(node_id(m["condition"], n), float(v))
        for s, h in eng.health().items():
            await self._put(node_id(m["health"], s), h)
        for s in SENSORS:
            await self._put(node_id(m["correction_in_force"], s), float(eng.correction_in_force(s)))
        for a, (c, p) in eng.actuators().items():
            await self._put(node_id(m["actuator_command"], a), float(c))
            await self._put(node_id(m["actuator_position"], a), float(p))
        await self._put(m["mode"], 2.0 if bool(eng.twin.gas_mode[0]) else 1.0)
        await self._put(m["shutdown"], bool(eng.shutdown))
        await self._put(m["load_applied"], float(eng.twin.load[0]))
        if self.modbus is not None:
            self.modbus.update(eng, view)
        # the clock last: a client that sees a new time sees the values of that time
        await self._put(m["time"], float(eng.twin.time))
        self.heartbeat += 1
        await self.server.write_attribute_value(self.nodes[m["heartbeat"]].nodeid,
                                                ua.DataValue(ua.Variant(self.heartbeat, ua.VariantType.UInt32)))

    async def _send_events(self) -> None:
        _, ua = _ua()
        sev = self.map["events"]
        for ev in self.engine.take_events():
            e = self.events.event
            e.Message = ua.LocalizedText(str(ev.get("message", "")))
            e.Severity = int(sev.get(str(ev.get("severity", "info")), 100))
            e.Kind = str(ev.get("kind", ""))
            e.Signal = str(ev.get("signal") or "")
            e.EngineTime = float(ev.get("time", math.nan))
            e.Origin = str(ev.get("source", ""))
            e.SourceName = "Engine"
            await self.events.trigger()

    async def _read_inputs(self) -> None:
        """Apply what clients wrote since the last step (a bad value is refused, logged, reset)."""
        eng = self.engine
        for nid, (what, var) in self.inputs.items():
            val = await var.read_value()
            if val == self._last_input.get(nid) or (isinstance(val, float) and isinstance(self._last_input.get(nid), float)
                                                      and math.isnan(val) and math.isnan(self._last_input[nid])):
                continue
            old = self._last_input.get(nid)
            try:
                if what == "load":
                    eng.set_load_demand(float(val))
                elif what == "ewg":
                    eng.set_imposed("waste_gate_valve", float(val))
                elif what.startswith("cf:"):
                    eng.set_correction_factor(what[3:], float(val))
                elif what.startswith("fault_"):
                    s = what.split(":", 1)[1]
                    inp = self.map["inputs"]
                    kind = await self.nodes[node_id(inp["fault_kind"], s)].read_value()
                    value = await self.nodes[node_id(inp["fault_value"], s)].read_value()
                    eng.set_live_fault(s, str(kind), float(value))
                    self._last_input[node_id(inp["fault_kind"], s)] = kind
                    self._last_input[node_id(inp["fault_value"], s)] = value
                log.info("input %s = %r applied at t = %.2f s", nid, val, eng.time)
                self._last_input[nid] = val
                eng._rec.event({"time": eng.time, "source": "OPCUA", "kind": "input", "signal": nid, "severity": "info",
                                "message": f"client wrote {nid} = {val!r}"})
            except (ValueError, TypeError) as exc:
                log.warning("input %s = %r refused: %s", nid, val, exc)
                eng._rec.event({"time": eng.time, "source": "OPCUA", "kind": "input_refused", "signal": nid,
                                "severity": "warning", "message": f"client write {nid} = {val!r} refused: {exc}"})
                await var.write_value(old)

    # ------------------------------------------------------------------ run
    async def run(self) -> None:
        """Serve until :meth:`stop` or the duration is reached."""
        Server, ua = _ua()
        from .security import secure_server

        server = Server()
        self.server = server
        await server.init()
        o = self.opt
        self.certificate = await secure_server(
            server, name=self.map["server"]["name"], role="engine-server", endpoint=f"opc.tcp://{o.host}:{o.port}/",
            kinds=o.security, users=o.users, trusted=o.trusted_certificates, certificate=o.certificate,
            private_key=o.private_key)
        idx = await server.register_namespace(self.map["server"]["namespace"])
        await self._build(server, idx)
        if self.opt.modbus_port is not None:
            from .modbus import ModbusMirror

            self.modbus = ModbusMirror(self.opt.host, self.opt.modbus_port)
            await self.modbus.start()
        eng, tf, dt = self.engine, self.opt.time_factor, self.engine.dt
        per_publish = max(1, int(round(self.opt.publish_period / dt)))
        async with server:
            await self._publish()
            self.ready.set()
            wall0, t0 = _time.monotonic(), eng.time
            next_pub = eng.k + per_publish
            try:
                while not self._stop.is_set():
                    if self.opt.duration is not None and eng.time >= self.opt.duration - 1e-9:
                        break
                    target = t0 + (_time.monotonic() - wall0) * tf
                    while eng.time < target and eng.k < next_pub:
                        eng.step()
                    if eng.k >= next_pub:
                        await self._publish()
                        await self._send_events()
                        await self._read_inputs()  # what clients wrote acts from the next step on
                        next_pub = eng.k + per_publish
                    lag = target - eng.time
                    if lag > 5.0 * tf:  # the machine cannot keep the pace: restart the clock
                        log.warning("serve-engine lags %.1f s of engine time: clock restarted", lag)
                        wall0, t0 = _time.monotonic(), eng.time
                    ahead = (eng.time - (t0 + (_time.monotonic() - wall0) * tf)) / tf
                    await asyncio.sleep(max(ahead, 0.0))
            finally:
                if self.modbus is not None:
                    await self.modbus.stop()


def serve_engine(scenario, options: ServeOptions, web: tuple[str, int] | None = None, model=None) -> None:
    """Run ``scenario``'s engine as an OPC UA server until Ctrl-C or the duration (blocking).

    Parameters
    ----------
    scenario : dftwin.scenario.Scenario
        The engine's scenario (operating point, load steps, FOS faults).
    options : ServeOptions
        Address, time factor, users and security of the server.
    web : (str, int), optional
        ``(host, port)`` of a browser console of the served engine: a read-only monitor
        (:class:`dftwin.live.client.Monitor`, anonymous, never writes) attached to this server in
        the same process, so the console shows what any client of the server sees, judged by the EDS.
    model : reference model, optional
        The console's EDS reference (default: the engine's shipped model).
    """
    eng = LiveEngine(scenario)
    srv = EngineServer(eng, options)
    if web is None:
        asyncio.run(srv.run())
    else:
        asyncio.run(serve_with_console(srv, options, web, model))


async def serve_with_console(srv: "EngineServer", options: ServeOptions, web: tuple[str, int], model=None):
    """Run ``srv`` and, once it listens, a read-only monitor of it serving the console on ``web``.

    Returns the monitor (its ``console`` holds the state the page shows) when the server stops.
    """
    from .client import Monitor
    from .nodes import load_tag_map

    if model is None:
        from ..ddmodel.default import load_default_model

        model = load_default_model()
    task = asyncio.create_task(srv.run())
    ready = asyncio.create_task(srv.ready.wait())
    await asyncio.wait([task, ready], return_when=asyncio.FIRST_COMPLETED)
    if task.done():
        ready.cancel()
        task.result()
        return None
    host = "127.0.0.1" if options.host in ("", "0.0.0.0", "::") else options.host
    mon = Monitor(f"opc.tcp://{host}:{options.port}", load_tag_map(None), model, None, web=web,
                  duration=options.duration)
    mtask = asyncio.create_task(mon.run())
    try:
        await task
    finally:
        mon.stop()
        try:
            await asyncio.wait_for(mtask, 10)
        except (asyncio.TimeoutError, TimeoutError):
            mtask.cancel()
    return mon
