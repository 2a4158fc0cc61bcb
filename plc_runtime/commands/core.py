"""plc-runtime run | check | schema | tags."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import urllib.parse
from pathlib import Path
from typing import Any

from ..comm import enabled_sections
from ..comm.listen import ListenError, check_free
from ..comm.versions import SUPPORTED, library_problems
from ..default_project import PROJECT_FILE
from ..image.tagtable import to_csv, to_markdown, to_table
from ..project.binding import validate
from ..project.loader import ConfigError, PlcConfig, load, with_overrides
from ..project.schema import SCHEMA
from . import port, positive_number, positive_seconds

log = logging.getLogger("plc_runtime.cli")
DEFAULT_CONFIG = "hmi_tags.yaml"
DEFAULT_HELP = (f"project file (default: {DEFAULT_CONFIG} of the current folder, else the "
                "default project shipped with plc-runtime)")


def default_config(fallback: bool = True) -> str:
    """``hmi_tags.yaml`` of the current folder if there is one, else (with ``fallback``) the
    default project inside the package, so that ``plc-runtime run`` works from any folder."""
    if not fallback or Path(DEFAULT_CONFIG).is_file():
        return DEFAULT_CONFIG
    return str(PROJECT_FILE)


def add_config_arg(
    p: argparse.ArgumentParser, positional: bool = False, *, fallback: bool = True
) -> None:
    """``--config FILE`` (or a positional FILE). ``fallback=False`` for commands that edit
    the file: they never edit the shipped default project unasked."""
    default = default_config(fallback)
    helptext = DEFAULT_HELP if fallback else f"project file (default {DEFAULT_CONFIG})"
    if positional:
        p.add_argument("config", nargs="?", default=default, help=helptext)
    else:
        p.add_argument("--config", "-c", default=default, help=helptext)


def load_or_report(path: str) -> PlcConfig | None:
    """The config, or None after printing every error to stderr."""
    try:
        return load(path)
    except ConfigError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        print(f"{path}: {len(exc.issues)} error(s); nothing was started", file=sys.stderr)
        return None


def report_libraries(cfg: PlcConfig) -> bool:
    """Whether the libraries of the enabled comm servers are of supported versions; if not,
    says so on stderr, one line each."""
    problems = library_problems(s for s in enabled_sections(cfg) if s in SUPPORTED)
    for line in problems:
        print(line, file=sys.stderr)
    return not problems


def register(sub: Any) -> None:
    p = sub.add_parser(
        "run", help="run the project (engine, I/O, Modbus, OPC UA and web HMI servers)"
    )
    add_config_arg(p)
    p.add_argument("--duration", type=positive_seconds, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--virtual",
        action="store_true",
        help="run on the virtual clock (as fast as possible, or --speed X)",
    )
    p.add_argument("--speed", type=positive_number, metavar="X",
                   help="with --virtual: X times real time")
    p.add_argument("--host", metavar="ADDR",
                   help="listen address of every server (default from the project: 127.0.0.1)")
    p.add_argument("--modbus-port", type=port, metavar="N", help="override comm.modbus.port")
    p.add_argument("--opcua-port", type=port, metavar="N", help="override the OPC UA port")
    p.add_argument("--mqtt-broker", metavar="URL",
                   help="publish Sparkplug B to this broker (mqtt://HOST:PORT); turns comm.mqtt on")
    p.add_argument("--web-port", type=port, metavar="N",
                   help="override comm.web.port (the operator web HMI; 0 picks a free port)")
    p.add_argument("--no-comm", action="store_true",
                   help="run without the Modbus, OPC UA, web and MQTT servers")
    p.add_argument("--in-process", action="store_true",
                   help="engine and comm servers in one process (default: separate processes "
                   "on the real clock, so client load cannot delay the scan)")
    p.add_argument("--data-dir", metavar="DIR", help="override project.data_dir")
    p.add_argument(
        "--log-level",
        dest="log_level_override",
        type=str.upper,
        choices=["DEBUG", "INFO", "WARNING", "ERROR"],
        help="any case",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("check", help="validate a project file; exit 0, or 2 with every error")
    add_config_arg(p, positional=True)
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("schema", help="print the JSON Schema of the project file")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("tags", help="print the tag table (with Modbus addresses, NodeIds)")
    add_config_arg(p)
    p.add_argument("--format", choices=["table", "csv", "md"], default="table")
    p.add_argument("--user-only", action="store_true", help="leave out the runtime's own tags")
    p.set_defaults(func=cmd_tags)


def cmd_run(args: argparse.Namespace) -> int:
    from ..runner.runtime import Runtime, ScaledClock
    from ..scan.clock import Clock, RealClock, VirtualClock
    from ..scan.retain import RetainNotSaved

    cfg = load_or_report(args.config)
    if cfg is None:
        return 2
    if args.speed is not None and not args.virtual:
        print("--speed goes with --virtual", file=sys.stderr)
        return 2
    data_dir = Path(args.data_dir) if args.data_dir else None
    if data_dir is None and Path(args.config).resolve() == PROJECT_FILE:
        # the shipped project's folder may be an installed package: its retained values,
        # certificates and history go to the current folder instead
        data_dir = Path(".plc-data").resolve()
        log.info("the default project keeps its data in %s (--data-dir to change)", data_dir)
    try:
        cfg = with_overrides(
            cfg,
            data_dir=data_dir,
            modbus_port=args.modbus_port,
            opcua_port=args.opcua_port,
            host=args.host,
            mqtt_broker=args.mqtt_broker,
            web_port=args.web_port,
        )
    except ValueError as exc:
        print(f"plc-runtime run: {exc}", file=sys.stderr)
        return 2
    clock: Clock
    if args.virtual:
        clock = ScaledClock(args.speed) if args.speed else VirtualClock()
    else:
        clock = RealClock()
    split = not (args.virtual or args.in_process or args.no_comm)
    if args.no_comm:
        cfg = with_overrides(cfg, modbus_enabled=False, opcua_enabled=False, web_enabled=False)
    if not report_libraries(cfg):
        return 1
    try:
        # built here in every mode: a program or driver that cannot bind is refused (exit 2)
        runtime = Runtime(cfg, clock, comm=not args.no_comm)
    except ConfigError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        return 2
    try:
        check_free(_listen_addresses(cfg))
        if split:
            from ..runner.split import SplitRuntime

            SplitRuntime(cfg).run(args.duration)
        else:
            runtime.run(args.duration)
    except ListenError as exc:  # a port in use: one line; the traceback only at DEBUG
        print(exc, file=sys.stderr)
        log.debug("could not listen", exc_info=True)
        return 1
    except RetainNotSaved as exc:  # a clean stop that lost retained values is a failure
        log.error("stopped, but %s", exc)
        return 1
    except (OSError, RuntimeError, TimeoutError) as exc:
        log.error("cannot run: %s", exc)
        return 1
    return 0


def _listen_addresses(cfg: PlcConfig) -> list[tuple[str, str, int, str]]:
    out = []
    if cfg.modbus.enabled:
        out.append(("Modbus TCP", cfg.modbus.host, cfg.modbus.port, "--modbus-port"))
    if cfg.opcua.enabled:
        url = urllib.parse.urlparse(cfg.opcua.endpoint)
        if url.port is not None:
            out.append(("OPC UA", url.hostname or "127.0.0.1", url.port, "--opcua-port"))
    return out


def cmd_check(args: argparse.Namespace) -> int:
    cfg = load_or_report(args.config)
    if cfg is None:
        return 2
    try:  # binding programs and the driver finds handles to undeclared tags
        validate(cfg)
    except ConfigError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        print(f"{args.config}: {len(exc.issues)} error(s)", file=sys.stderr)
        return 2
    if not report_libraries(cfg):
        return 1
    user = cfg.user_tags
    on_mb = sum(1 for t in user if t.modbus)
    print(
        f"{args.config}: OK: project '{cfg.project.name}', {len(cfg.tasks)} task(s), "
        f"{len(cfg.programs)} program(s), {len(user)} tag(s) ({on_mb} on Modbus, "
        f"{sum(1 for t in user if t.retain)} retained) + {len(cfg.tags) - len(user)} "
        f"system tags, I/O driver '{cfg.io.driver}'"
    )
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    print(json.dumps(SCHEMA, indent=2))
    return 0


def cmd_tags(args: argparse.Namespace) -> int:
    cfg = load_or_report(args.config)
    if cfg is None:
        return 2
    tags = cfg.user_tags if args.user_only else cfg.tags
    out = {"csv": to_csv, "md": to_markdown, "table": to_table}[args.format](tags)
    sys.stdout.write(out)
    return 0
