"""plc-runtime read | write | health: talk to a running runtime over Modbus TCP."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from ..comm.modbus.tagclient import TagClient, TagClientError, parse_assignment
from ..image.systags import STATE_NAMES, STATE_RUN
from . import count, positive_seconds, remote_port
from .core import add_config_arg, load_or_report


def _common(p: argparse.ArgumentParser) -> None:
    add_config_arg(p)
    p.add_argument("--host", default="127.0.0.1", help="runtime address (default 127.0.0.1)")
    p.add_argument("--port", type=remote_port, help="Modbus port (default: the project's)")
    p.add_argument("--timeout", type=positive_seconds, default=2.0, metavar="S",
                   help="give up when the runtime does not answer in S seconds (default 2)")


def register(sub: Any) -> None:
    p = sub.add_parser("read", help="read tags of a running runtime (Modbus TCP)")
    _common(p)
    p.add_argument("tags", nargs="+", metavar="TAG")
    p.add_argument("--every", type=positive_seconds, metavar="S",
                   help="poll every S seconds until Ctrl-C")
    p.add_argument("--count", type=count, metavar="N", help="with --every: stop after N polls")
    p.set_defaults(func=cmd_read)

    p = sub.add_parser("write", help="write tags of a running runtime (Modbus TCP)")
    _common(p)
    p.add_argument("assignments", nargs="+", metavar="TAG=VALUE")
    p.set_defaults(func=cmd_write)

    p = sub.add_parser(
        "health",
        help="exit 0 if the runtime is healthy, else 1 with the reason",
        description="Healthy means: the runtime answers over Modbus TCP within --timeout, "
        "plc.state is RUN, every task's task.<name>.state is RUN, and plc.cycle_count "
        "advances between two reads a moment apart. Anything else is unhealthy (exit 1), "
        "with every reason on one line.",
    )
    _common(p)
    p.set_defaults(func=cmd_health)


def _fmt(value: bool | int | float, unit: str) -> str:
    text = f"{value:.6g}" if isinstance(value, float) else str(value).upper() \
        if isinstance(value, bool) else str(value)
    return f"{text} {unit}".rstrip()


def cmd_read(args: argparse.Namespace) -> int:
    cfg = load_or_report(args.config)
    if cfg is None:
        return 2
    try:
        with TagClient(cfg, args.host, args.port, args.timeout) as client:
            for name in args.tags:
                client.spec(name)
            n = 0
            while True:
                values = client.read(args.tags)
                stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
                units = {t.name: t.unit for t in cfg.tags}
                line = "  ".join(f"{k}={_fmt(v, units[k])}" for k, v in values.items())
                print(f"{stamp}  {line}" if args.every else line, flush=True)
                n += 1
                if not args.every or (args.count and n >= args.count):
                    return 0
                time.sleep(args.every)
    except ValueError as exc:
        print(f"plc-runtime read: {exc}", file=sys.stderr)
        return 2
    except TagClientError as exc:
        print(f"plc-runtime read: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0


def cmd_write(args: argparse.Namespace) -> int:
    cfg = load_or_report(args.config)
    if cfg is None:
        return 2
    try:
        values = dict(parse_assignment(a, cfg) for a in args.assignments)
        with TagClient(cfg, args.host, args.port, args.timeout) as client:
            client.write(values)
    except ValueError as exc:
        print(f"plc-runtime write: {exc}; nothing was written", file=sys.stderr)
        return 2
    except TagClientError as exc:
        print(f"plc-runtime write: {exc}", file=sys.stderr)
        return 1
    print("written: " + ", ".join(f"{k}={v}" for k, v in values.items()))
    return 0


def cmd_health(args: argparse.Namespace) -> int:
    cfg = load_or_report(args.config)
    if cfg is None:
        return 2
    tasks = [f"task.{t.name}.state" for t in cfg.tasks]
    names = ["plc.state", "plc.cycle_count", *tasks]
    try:
        with TagClient(cfg, args.host, args.port, args.timeout) as client:
            first = client.read(names)
            time.sleep(min(0.5, max(0.05, 5 * min(t.interval_ms for t in cfg.tasks) / 1000)))
            second = client.read(names)
    except TagClientError as exc:
        print(f"unhealthy: {exc}")
        return 1

    def name(state: bool | int | float) -> str:
        return str(STATE_NAMES.get(int(state), state))

    reasons = []
    if int(second["plc.state"]) != STATE_RUN:
        reasons.append(f"PLC in {name(second['plc.state'])}")
    for tag, task in zip(tasks, cfg.tasks, strict=True):
        if int(second[tag]) != STATE_RUN:
            reasons.append(f"task '{task.name}' in {name(second[tag])}")
    if second["plc.cycle_count"] == first["plc.cycle_count"]:
        reasons.append("the scan is not advancing")
    if reasons:
        print(f"unhealthy: {'; '.join(reasons)}")
        return 1
    print(f"healthy: RUN, {len(tasks)} task(s) in RUN, cycle {second['plc.cycle_count']}")
    return 0
