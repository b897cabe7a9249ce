"""Command-line entry points ``dftwin serve-engine`` and ``dftwin monitor``.

``register_cli(subparsers)`` adds both to the ``dftwin`` parser (src/dftwin/cli.py calls it).
Passwords never go on the command line: ``DFTWIN_OPCUA_PASSWORD`` or ``--password-file`` holds it.
"""

from __future__ import annotations

import argparse
import math
import os

from ..errors import DftwinInputError

from .security import PASSWORD_ENV, parse_client_security, parse_endpoints, read_password


def _need_extra() -> None:
    try:
        import asyncua  # noqa: F401
        import pymodbus  # noqa: F401
    except ImportError as exc:
        raise DftwinInputError(f"live operation needs the optional extra 'live' ({exc.name} missing): "
                               "pip install 'dftwin[live]'") from None


def _port(v: str) -> int:
    try:
        p = int(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port {v!r}: an integer 1 .. 65535") from None
    if not 1 <= p <= 65535:
        raise argparse.ArgumentTypeError(f"port {p}: allowed 1 .. 65535")
    return p


def _positive(v: str) -> float:
    try:
        x = float(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{v!r}: a number > 0") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{v!r}: a number > 0")
    return x


def _password(user: str | None, password_file: str | None = None) -> str | None:
    if user is None:
        if password_file is not None:
            raise DftwinInputError("--password-file: goes with --user NAME")
        return None
    return read_password(f"--user {user}", password_file)


def _files(opt: str, *paths) -> None:
    for p in paths:
        if p is not None and not os.path.isfile(p):
            raise DftwinInputError(f"{opt} {p}: no such file")


def _pair(a, b, opt_a: str, opt_b: str) -> None:
    if (a is None) != (b is None):
        raise DftwinInputError(f"{opt_a} and {opt_b} go together")
    _files(opt_a, a)
    _files(opt_b, b)


def _web(value: str | None) -> tuple[str, int] | None:
    """``--web HOST:PORT`` or ``:PORT`` (127.0.0.1: this machine only) as ``(host, port)``."""
    if value is None:
        return None
    host, _, port = value.rpartition(":")
    try:
        return (host or "127.0.0.1", _port(port))
    except argparse.ArgumentTypeError as exc:
        raise DftwinInputError(f"--web {value!r}: HOST:PORT or :PORT ({exc})") from None


def cmd_serve_engine(args) -> int:
    """``dftwin serve-engine``."""
    _need_extra()
    from ..cases import case_scenario
    from ..scenario import load_scenario
    from .server import ServeOptions, serve_engine

    if args.scenario is not None:
        sc = load_scenario(args.scenario)
    else:
        try:
            sc = case_scenario(args.case)
        except (KeyError, FileNotFoundError, ValueError):
            raise DftwinInputError(f"--case {args.case!r}: allowed U-1, U-2") from None
    if not 0.01 <= args.time_factor <= 100:
        raise DftwinInputError(f"--time-factor {args.time_factor:g}: allowed 0.01 .. 100")
    users = {} if args.user is None else {args.user: _password(args.user, args.password_file)}
    kinds = parse_endpoints(args.security)
    _pair(args.certificate, args.private_key, "--certificate", "--private-key")
    for c in args.trust_certificate:
        _files("--trust-certificate", c)
    opt = ServeOptions(host=args.host, port=args.port, time_factor=args.time_factor, duration=args.duration, users=users,
                       modbus_port=args.modbus_port, security=kinds, trusted_certificates=tuple(args.trust_certificate),
                       certificate=args.certificate, private_key=args.private_key)
    writers = ([f"user {args.user}"] if args.user else []) + [f"{len(args.trust_certificate)} trusted certificate(s)"] * bool(
        args.trust_certificate)
    print(f"dftwin serve-engine: {sc.name} on opc.tcp://{args.host}:{args.port} (time factor {args.time_factor:g}; "
          f"endpoints {' + '.join(kinds)}; writes {'by ' + ', '.join(writers) if writers else 'disabled: read-only'})"
          + (f"; Modbus TCP on {args.host}:{args.modbus_port}" if args.modbus_port else ""), flush=True)
    web = _web(args.web)
    if web is not None:
        print(f"dftwin serve-engine: console on http://{web[0]}:{web[1]}/ (a read-only monitor of this server)",
              flush=True)
    try:
        serve_engine(sc, opt, web=web)
    except OSError as exc:
        raise DftwinInputError(f"--port {args.port}: cannot listen on {args.host} ({exc.strerror or exc})") from None
    return 0


def cmd_monitor(args) -> int:
    """``dftwin monitor``."""
    _need_extra()
    from ..ddmodel.default import load_default_model
    from .client import monitor
    from .nodes import load_tag_map

    if not args.url.startswith("opc.tcp://"):
        raise DftwinInputError(f"server address {args.url!r}: must be opc.tcp://HOST:PORT")
    tags = load_tag_map(args.tags)
    security = parse_client_security(args.security)
    _pair(args.certificate, args.private_key, "--certificate", "--private-key")
    _pair(args.user_certificate, args.user_key, "--user-certificate", "--user-key")
    _files("--server-certificate", args.server_certificate)
    if args.user is not None and args.user_certificate is not None:
        raise DftwinInputError("--user and --user-certificate: one identity at a time")
    if security is None and args.certificate is not None:
        raise DftwinInputError("--certificate: goes with --security Basic256Sha256,Sign|SignAndEncrypt")
    if args.closed_loop and args.user is None and args.user_certificate is None and args.certificate is None:
        raise DftwinInputError("--closed-loop: the writes need --user (password in " + PASSWORD_ENV + " or --password-file), "
                               "--user-certificate, or a --certificate the server trusts")
    password = _password(args.user, args.password_file)
    publish = None
    if args.publish is not None:
        if not args.publish.startswith("opc.tcp://") or not args.publish.rpartition(":")[2].rstrip("/").isdigit():
            raise DftwinInputError(f"--publish {args.publish!r}: must be opc.tcp://HOST:PORT")
        _port(args.publish.rpartition(":")[2].rstrip("/"))
        publish = {"url": args.publish, "security": parse_endpoints(args.publish_security)}
    if args.out is not None and os.path.isdir(args.out) and os.listdir(args.out) and not args.force:
        raise DftwinInputError(f"--out {args.out}: the directory is not empty (use --force)")
    web = _web(args.web)
    model = load_default_model()
    if web is not None:
        print(f"dftwin monitor: console on http://{web[0]}:{web[1]}/", flush=True)
    if publish is not None:
        print(f"dftwin monitor: verdicts published on {args.publish} (read-only)", flush=True)
    sec = {"security": security, "certificate": args.certificate, "private_key": args.private_key,
           "server_certificate": args.server_certificate, "user_certificate": args.user_certificate, "user_key": args.user_key}
    s = monitor(args.url, tags, model, args.out, closed_loop=args.closed_loop, user=args.user, password=password,
                action_interval=args.action_interval, duration=args.duration, web=web, security=sec, publish=publish)
    live = s["live"]
    print(f"dftwin monitor: {live['eds_cycles']} EDS cycles to engine time {live['engine_time_end']:.1f} s, "
          f"{len(s['detections'])} detections, {len(s['corrections'])} corrections, {len(live['writes'])} writes, "
          f"{live['reconnects']} reconnects" + (f"; written to {args.out}" if args.out else ""))
    return 0


def register_cli(sub) -> None:
    """Add ``serve-engine`` and ``monitor`` to the ``dftwin`` subparsers."""
    p = sub.add_parser("serve-engine", help="run the twin as a virtual engine: an OPC UA server (and a Modbus TCP mirror)",
                       description="The twin (plant, ECS, FOS, AMS, ESS; no EDS inside) in real time or at a time factor, "
                                   "as an OPC UA server. Anonymous clients read; writes need --user (password in "
                                   f"{PASSWORD_ENV}). See docs/live.md.")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--case", default="U-2", help="built-in case (U-1, U-2; default U-2)")
    src.add_argument("--scenario", default=None, help="a scenario file instead of a case")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=_port, default=4840, help="OPC UA port (default 4840)")
    p.add_argument("--time-factor", type=_positive, default=1.0, help="engine seconds per wall second (default 1)")
    p.add_argument("--duration", type=_positive, default=None, help="stop at this engine time [s] (default: run on)")
    p.add_argument("--user", default=None, help="the user who may write (password in " + PASSWORD_ENV + " or --password-file)")
    p.add_argument("--password-file", default=None, help="file whose first line is the --user's password")
    p.add_argument("--trust-certificate", action="append", default=[], metavar="FILE",
                   help="a client certificate (DER/PEM) whose holder may write; repeatable")
    p.add_argument("--security", default="all",
                   help="endpoints offered: 'all' (default: None, Basic256Sha256,Sign, Basic256Sha256,SignAndEncrypt) or "
                        "kinds joined by '+', e.g. 'Basic256Sha256,SignAndEncrypt'")
    p.add_argument("--certificate", default=None, help="server certificate file (default: self-signed, made on first use)")
    p.add_argument("--private-key", default=None, help="the server certificate's private key (PEM)")
    p.add_argument("--modbus-port", type=_port, default=None, help="also serve the readings as Modbus TCP registers")
    p.add_argument("--web", default=None, help="browser console of the served engine on HOST:PORT (':8080' = "
                                               "127.0.0.1:8080, this machine only); the EDS judges it read-only")
    p.set_defaults(func=cmd_serve_engine)

    p = sub.add_parser("monitor", help="run the EDS live as an OPC UA client of an engine",
                       description="Subscribe to an engine's OPC UA server, run the EDS on it and write events.jsonl and "
                                   "summary.json like `simulate --out`. --closed-loop writes the corrections back.")
    p.add_argument("url", help="opc.tcp://HOST:PORT")
    p.add_argument("--tags", default=None, help="tag map (default: the built-in map of a dftwin engine server)")
    p.add_argument("--closed-loop", action="store_true", help="write the correction factors and the EWG imposition (off by default)")
    p.add_argument("--user", default=None, help="user for the writes (password in " + PASSWORD_ENV + " or --password-file)")
    p.add_argument("--password-file", default=None, help="file whose first line is the --user's password")
    p.add_argument("--security", default=None, help="secure channel: Basic256Sha256,Sign or Basic256Sha256,SignAndEncrypt "
                                                    "(default: plain channel)")
    p.add_argument("--certificate", default=None, help="the monitor's application certificate (default: self-signed, made "
                                                       "on first use)")
    p.add_argument("--private-key", default=None, help="its private key (PEM)")
    p.add_argument("--server-certificate", default=None, help="pin the server's certificate (default: taken from its endpoints)")
    p.add_argument("--user-certificate", default=None, help="an X509 user identity instead of --user")
    p.add_argument("--user-key", default=None, help="the --user-certificate's private key (PEM)")
    p.add_argument("--publish", default=None, help="publish verdicts, references, zones, CFs and sensor health on this "
                                                   "OPC UA server of the monitor's own, opc.tcp://HOST:PORT")
    p.add_argument("--publish-security", default="all", help="endpoints of the --publish server (as serve-engine --security)")
    p.add_argument("--action-interval", type=_positive, default=None, help="EDS minimum time between actions [s]")
    p.add_argument("--duration", type=_positive, default=None, help="stop at this engine time [s]")
    p.add_argument("--out", default=None, help="directory for events.jsonl and summary.json")
    p.add_argument("--force", action="store_true", help="write into a non-empty --out")
    p.add_argument("--web", default=None, help="browser console on HOST:PORT (':8080' = 127.0.0.1:8080, this machine only)")
    p.set_defaults(func=cmd_monitor)


def main(argv=None) -> int:
    """``python -m dftwin.live.cli serve-engine|monitor ...`` (the same commands as ``dftwin``)."""
    import sys

    ap = argparse.ArgumentParser(prog="python -m dftwin.live.cli")
    register_cli(ap.add_subparsers(dest="command", required=True))
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DftwinInputError as exc:
        print(f"dftwin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
