"""Load and validate the project file into frozen objects.

``load(path)`` returns a ``PlcConfig`` or raises ``ConfigError`` listing every problem of
the file at once, each as ``FILE:LINE:COL: message``. Checks, in order: YAML syntax;
structure against the JSON Schema (unknown keys, wrong types, bad enum values); then the
meaning (duplicate names, Modbus tables and overlapping addresses, values in range, tasks
naming programs that exist, program classes and their parameters, the I/O driver).
"""

from __future__ import annotations

import ipaddress
import urllib.parse
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import ValidationError

from ..image.systags import system_tag_specs
from ..image.tagspec import TagSpec
from ..io import resolve_driver
from ..program.api import resolve_program_class
from ..program.params import build_params, suggest
from .model import (
    ConfigError,
    ConfigIssue,
    InstanceSpec,
    IoSpec,
    ModbusSettings,
    MqttSettings,
    OpcuaSettings,
    PlcConfig,
    ProgramSpec,
    ProjectSettings,
    TaskSpec,
    UserSpec,
    WebSettings,
    Where,
    broker_url_ok,
    with_overrides,
)
from .report import Reporter, article, describe
from .schema import SCHEMA
from .st_entry import StPending, build_st_program, check_st_pins
from .tag_rules import TagRules
from .yamlmarks import Path as YPath
from .yamlmarks import YamlSyntaxError, load_marked

__all__ = [
    "ConfigError",
    "ConfigIssue",
    "InstanceSpec",
    "IoSpec",
    "ModbusSettings",
    "MqttSettings",
    "OpcuaSettings",
    "PlcConfig",
    "ProgramSpec",
    "ProjectSettings",
    "TaskSpec",
    "UserSpec",
    "WebSettings",
    "Where",
    "load",
    "loads",
    "with_overrides",
]

DEFAULT_WRITE_TIMEOUT_MS = 500.0


def load(path: str | Path) -> PlcConfig:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(
            [ConfigIssue(str(p), 1, 1, f"cannot read the file: {exc.strerror}")]
        ) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            [ConfigIssue(str(p), 1, 1, f"the file is not UTF-8 text: {exc.reason}")]
        ) from None
    return loads(text, filename=str(p), base_dir=p.resolve().parent)


def loads(text: str, filename: str = "<string>", base_dir: Path | None = None) -> PlcConfig:
    return _Loader(text, filename, base_dir or Path.cwd()).run()


class _Loader:
    """The passes over one project file, in order: YAML, schema, meaning. Every pass reports
    into one ``Reporter``; the tag table's rules are ``TagRules``'."""

    def __init__(self, text: str, filename: str, base_dir: Path) -> None:
        self.text = text
        self.base_dir = base_dir
        self.report = Reporter(filename)
        self.tag_rules = TagRules(self.report)
        self.st_pending: list[StPending] = []  # ST programs whose pins wait for the tags

    def run(self) -> PlcConfig:
        data = self.yaml_pass()
        self.schema_pass(data)
        cfg = self.semantic_pass(data)
        if self.report.issues or cfg is None:
            raise ConfigError(self.report.issues)
        return cfg

    def yaml_pass(self) -> dict[str, Any]:
        """The file as plain data, with each value's position kept in the reporter."""
        report = self.report
        try:
            data, report.marks, problems = load_marked(self.text)
        except YamlSyntaxError as exc:
            raise ConfigError([ConfigIssue(report.file, exc.line, exc.col, str(exc))]) from None
        for (line, col), msg in problems:
            report.issues.append(ConfigIssue(report.file, line, col, msg))
        if not isinstance(data, dict):
            report.issues.append(ConfigIssue(
                report.file, 1, 1,
                "the project file must be a mapping with at least 'tasks' and 'tags'",
            ))
            raise ConfigError(report.issues)
        return data

    def schema_pass(self, data: dict[str, Any]) -> None:
        validator = Draft202012Validator(SCHEMA)
        for error in validator.iter_errors(data):
            self.schema_error(error)

    def schema_error(self, e: ValidationError) -> None:
        path: YPath = tuple(e.absolute_path)
        kind = e.validator
        inst = e.instance
        if kind == "additionalProperties" and isinstance(inst, dict):
            allowed = list((e.schema.get("properties") or {}).keys())
            for k in inst:
                if k not in allowed:
                    self.report.err(
                        (*path, k),
                        f"unknown key '{k}'{suggest(k, allowed)} "
                        f"(allowed here: {', '.join(allowed)})",
                        key=True,
                    )
            return
        if kind == "required" and isinstance(inst, dict):
            for r in e.validator_value:
                if r not in inst:
                    self.report.err(path, f"missing required key '{r}'")
            return
        if kind == "type":
            want = e.validator_value
            want_s = " or ".join(want) if isinstance(want, list) else want
            self.report.err(path, f"must be {article(want_s)}, not {describe(inst)}")
            return
        if kind == "enum":
            opts = [str(o) for o in e.validator_value]
            hint = suggest(str(inst), opts) if isinstance(inst, str) else ""
            self.report.err(path, f"{inst!r} is not allowed{hint}; use one of {', '.join(opts)}")
            return
        if kind == "pattern":
            self.report.err(
                path,
                f"'{inst}' is not a valid name: use letters, digits and '_', "
                "starting with a letter (tags may be dotted: area.name)",
            )
            return
        if kind in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
            rel = {
                "minimum": "at least",
                "exclusiveMinimum": "more than",
                "maximum": "at most",
                "exclusiveMaximum": "less than",
            }[kind]
            self.report.err(path, f"{inst!r} is out of bounds: must be {rel} {e.validator_value}")
            return
        if kind in ("minItems", "maxItems") and path and path[-1] == "range":
            self.report.err(path, "range must be a list of two numbers: [low, high]")
            return
        if kind == "minItems":
            self.report.err(path, f"must list at least {e.validator_value} item(s)")
            return
        self.report.err(path, e.message)

    # --- semantic checks ---

    def semantic_pass(self, data: dict[str, Any]) -> PlcConfig | None:
        project = self.build_project(data.get("project") or {})
        modbus = self.build_modbus(data.get("comm", {}).get("modbus") or {})
        opcua = self.build_opcua(data.get("comm", {}).get("opcua") or {}, project)
        mqtt_data = data.get("comm", {}).get("mqtt") or {}
        web = self.build_web(data.get("comm", {}).get("web") or {})
        programs = self.build_programs(data.get("programs") or [])
        # names declared in 'programs', loaded or not: a task naming a program whose class
        # failed to load is not told the program does not exist
        declared = {d["name"] for d in data.get("programs") or []
                    if isinstance(d, dict) and isinstance(d.get("name"), str)}
        tasks = self.build_tasks(data.get("tasks") or [], declared)
        tags = self.tag_rules.build_tags(data.get("tags") or [])
        system = system_tag_specs(
            [t.name for t in tasks], project.modbus_register_base, project.modbus_coil_base
        )
        all_tags = tags + system
        check_st_pins(self.report, self.st_pending, {t.name: t for t in all_tags})
        self.tag_rules.check_modbus_map(all_tags, modbus)
        self.tag_rules.check_opcua_paths(all_tags)
        instances = self.build_instances(
            data.get("instances") or [], {t.name for t in all_tags}, declared
        )
        mqtt = self.build_mqtt(mqtt_data, project, all_tags)
        io = self.build_io(data.get("io") or {})
        write_timeout_ms = self.build_write_timeout(data.get("comm") or {}, tasks)
        if self.report.issues or io is None:
            return None
        return PlcConfig(
            path=Path(self.report.file),
            project=project,
            io=io,
            tasks=tuple(tasks),
            programs=tuple(programs),
            modbus=modbus,
            opcua=opcua,
            tags=tuple(all_tags),
            instances=tuple(instances),
            mqtt=mqtt,
            write_timeout_ms=write_timeout_ms,
            web=web,
            tag_where=self.tag_rules.tag_where,
        )

    def build_write_timeout(self, comm: dict[str, Any], tasks: list[TaskSpec]) -> float:
        """``comm.write_timeout_ms``: by default 500 ms, or 3 cycles of the fastest task
        (client writes are latched at every task's cycle) when that is longer."""
        fastest = min((t.interval_ms for t in tasks), default=0.0)
        default = max(DEFAULT_WRITE_TIMEOUT_MS, 3 * fastest)
        if self.report.is_bad(("comm", "write_timeout_ms")) or "write_timeout_ms" not in comm:
            return default
        value = float(comm["write_timeout_ms"])
        if value < fastest:
            self.report.err(
                ("comm", "write_timeout_ms"),
                f"{value:g} ms is shorter than one cycle of the fastest task ({fastest:g} "
                "ms): every client write would be refused; give at least 3 cycles",
            )
        return value

    def build_project(self, d: dict[str, Any]) -> ProjectSettings:
        if self.report.is_bad(("project",)):
            return ProjectSettings()
        st = d.get("system_tags") or {}
        data_dir = Path(d.get("data_dir", ".plc-data"))
        if not data_dir.is_absolute():
            data_dir = self.base_dir / data_dir
        return ProjectSettings(
            name=d.get("name", "plc"),
            description=d.get("description", ""),
            data_dir=data_dir,
            retain_interval_ms=d.get("retain_interval_ms", 1000),
            modbus_register_base=st.get("modbus_register_base", 9000),
            modbus_coil_base=st.get("modbus_coil_base", 9000),
        )

    def build_modbus(self, d: dict[str, Any]) -> ModbusSettings:
        base: YPath = ("comm", "modbus")
        if self.report.is_bad(base):
            return ModbusSettings()
        self._check_host(base, d.get("host", "127.0.0.1"))
        fields = {k: d[k] for k in d}
        return ModbusSettings(**fields)

    def _check_host(self, base: YPath, host: str) -> None:
        if host != "localhost":
            try:
                ipaddress.ip_address(host)
            except ValueError:
                self.report.err(
                    (*base, "host"),
                    f"'{host}' is not an IP address; use 127.0.0.1 "
                    "(local only, the default) or 0.0.0.0 (all interfaces)",
                )

    def build_web(self, d: dict[str, Any]) -> WebSettings:
        base: YPath = ("comm", "web")
        if self.report.is_bad(base):
            return WebSettings()
        host = d.get("host", WebSettings.host)
        self._check_host(base, host)
        paths = {}
        for key in ("certificate", "private_key"):
            if key in d:
                p = Path(d[key])
                paths[key] = p if p.is_absolute() else self.base_dir / p
        if len(paths) == 1:
            missing = ({"certificate", "private_key"} - set(paths)).pop()
            self.report.err(
                (*base, next(iter(paths))),
                f"TLS needs both a certificate and a private_key; add {missing}",
            )
        return WebSettings(
            enabled=d.get("enabled", True),
            host=host,
            port=d.get("port", WebSettings.port),
            **paths,
        )

    def build_mqtt(
        self, d: dict[str, Any], project: ProjectSettings, tags: list[TagSpec]
    ) -> MqttSettings:
        base: YPath = ("comm", "mqtt")
        default = MqttSettings(edge_node_id=project.name)
        if self.report.is_bad(base):
            return default
        broker = d.get("broker", default.broker)
        if not broker_url_ok(broker):
            self.report.err((*base, "broker"),
                            f"'{broker}' is not an MQTT broker URL; write mqtt://HOST:PORT, "
                            "e.g. mqtt://127.0.0.1:1883 (mqtts:// is not supported yet)")
        by_name = {t.name: t for t in tags}
        deadband = d.get("deadband", 0.0)
        per_tag: dict[str, float] = {}
        if isinstance(deadband, dict):
            per_tag = {k: float(v) for k, v in deadband.items() if k != "default"}
            deadband = deadband.get("default", 0.0)
            for name in per_tag:
                if name not in by_name:
                    self.report.err((*base, "deadband", name), f"no tag '{name}' is declared")
        accept = d.get("accept_commands", False)
        if isinstance(accept, list):
            for i, name in enumerate(accept):
                tag = by_name.get(name)
                if tag is None:
                    self.report.err((*base, "accept_commands", i), f"no tag '{name}' is declared")
                elif not tag.writable:
                    self.report.err((*base, "accept_commands", i),
                                    f"tag '{name}' is not access: readwrite")
            accept = tuple(accept)
        edge = d.get("edge_node_id", project.name)
        if any(c in edge for c in "/+#"):
            self.report.err((*base, "edge_node_id"),
                            f"'{edge}' cannot be a Sparkplug id: no '/', '+' or '#' (set "
                            "comm.mqtt.edge_node_id, the default is the project name)")
        return MqttSettings(
            enabled=d.get("enabled", False),
            broker=broker,
            username=d.get("username", ""),
            password_env=d.get("password_env", ""),
            group_id=d.get("group_id", default.group_id),
            edge_node_id=edge,
            device_id=d.get("device_id", default.device_id),
            publish_period_ms=float(d.get("publish_period_ms", default.publish_period_ms)),
            deadband=float(deadband),
            tag_deadband=tuple(per_tag.items()),
            accept_commands=accept,
        )

    def build_opcua(self, d: dict[str, Any], project: ProjectSettings) -> OpcuaSettings:
        base: YPath = ("comm", "opcua")
        if self.report.is_bad(base):
            return OpcuaSettings()
        endpoint = d.get("endpoint", OpcuaSettings.endpoint)
        try:  # urlparse itself refuses some strings (an unbalanced "[" of an IPv6 host)
            url = urllib.parse.urlparse(endpoint)
            port_ok = url.port is not None
            host_ok = bool(url.hostname) and url.scheme == "opc.tcp"
        except ValueError:
            port_ok = host_ok = False
        if not host_ok or not port_ok:
            self.report.err(
                (*base, "endpoint"),
                f"'{endpoint}' is not an OPC UA endpoint; write "
                "opc.tcp://HOST:PORT/PATH, e.g. opc.tcp://127.0.0.1:4840/plc",
            )
        users = []
        seen: set[str] = set()
        for i, u in enumerate(d.get("users") or []):
            if u["name"] in seen:
                self.report.err((*base, "users", i, "name"), f"user '{u['name']}' is listed twice")
            seen.add(u["name"])
            if not u["password_hash"].startswith(("scrypt$", "pbkdf2_sha256$")):
                self.report.err(
                    (*base, "users", i, "password_hash"),
                    "not a password hash made by "
                    "`plc-runtime user add` (plain passwords are never stored)",
                )
            users.append(UserSpec(u["name"], u["role"], u["password_hash"]))

        def path_of(key: str) -> Path | None:
            if key not in d:
                return None
            p = Path(d[key])
            return p if p.is_absolute() else self.base_dir / p

        return OpcuaSettings(
            enabled=d.get("enabled", True),
            endpoint=endpoint,
            namespace=d.get("namespace", f"urn:plc-runtime:{project.name}"),
            security=tuple(dict.fromkeys(d.get("security", ["none"]))),
            certificate=path_of("certificate"),
            private_key=path_of("private_key"),
            trusted_clients=path_of("trusted_clients"),
            anonymous="off" if d.get("anonymous", "read") is False else d.get("anonymous", "read"),
            users=tuple(users),
            history_period_s=d.get("history_period_s", 3600.0),
        )

    def build_programs(self, items: list[Any]) -> list[ProgramSpec]:
        out: list[ProgramSpec] = []
        seen: dict[str, int] = {}
        for i, d in enumerate(items):
            path: YPath = ("programs", i)
            if self.report.is_bad(path):
                continue
            name = d["name"]
            if name in seen:
                self.report.err(
                    (*path, "name"),
                    f"program '{name}' is declared twice (first as programs[{seen[name]}])",
                )
                continue
            seen[name] = i
            if "class" not in d or "source" in d:
                self.build_st_program(path, d, out)
                continue
            try:
                cls = resolve_program_class(d["class"], self.base_dir)
            except LookupError as exc:
                self.report.err((*path, "class"), str(exc))
                continue
            except Exception as exc:  # a broken module: say what broke, do not crash
                self.report.err(
                    (*path, "class"), f"loading '{d['class']}' raised {type(exc).__name__}: {exc}"
                )
                continue
            params, errors = build_params(cls.Params, d.get("params") or {})
            for sub, msg in errors:
                self.report.err((*path, "params", *sub), msg, key=bool(sub))
            if errors:
                continue
            out.append(ProgramSpec(name, d["class"], cls, params, self.report.where(path)))
        return out

    def build_st_program(self, path: YPath, d: dict[str, Any], out: list[ProgramSpec]) -> None:
        """A program entry with ``source:``, a Structured Text file (see ``st_entry``)."""
        if "source" not in d:
            self.report.err(path, "missing required key 'class' (a Python program, "
                                  "module:Class) or 'source' (a Structured Text file)")
            return
        built = build_st_program(self.report, self.base_dir, path, d)
        if built is not None:
            out.append(built[0])
            self.st_pending.append(built[1])

    def build_tasks(self, items: list[Any], program_names: set[str]) -> list[TaskSpec]:
        out: list[TaskSpec] = []
        seen: dict[str, int] = {}
        owner: dict[str, str] = {}
        for i, d in enumerate(items):
            path: YPath = ("tasks", i)
            if self.report.is_bad(path):
                # a task with a structural error still has its program names checked
                if isinstance(d, dict) and not self.report.is_bad_within((*path, "programs")):
                    self.check_task_programs(path, d.get("programs"), program_names, {})
                continue
            name = d["name"]
            if name in seen:
                self.report.err(
                    (*path, "name"),
                    f"task '{name}' is declared twice (first as tasks[{seen[name]}])",
                )
                continue
            seen[name] = i
            interval = float(d["interval_ms"])
            if interval < 0.1:
                self.report.err(
                    (*path, "interval_ms"),
                    f"{interval} ms is too short; the shortest cycle is 0.1 ms",
                )
            progs = d.get("programs") or []
            self.check_task_programs(path, progs, program_names, owner, name)
            out.append(
                TaskSpec(
                    name=name,
                    interval_ms=interval,
                    programs=tuple(progs),
                    watchdog_ms=float(d.get("watchdog_ms", max(150.0, interval))),
                    overrun=d.get("overrun", "skip"),
                    priority=d.get("priority", 50),
                    where=self.report.where(path),
                )
            )
        return out

    def check_task_programs(self, path: YPath, progs: object, program_names: set[str],
                            owner: dict[str, str], task: str = "") -> None:
        """Each program a task names must be declared, and run in no other task."""
        if not isinstance(progs, list):
            return
        for j, p in enumerate(progs):
            if not isinstance(p, str):
                continue
            if p not in program_names:
                self.report.err(
                    (*path, "programs", j),
                    f"no program named '{p}' in 'programs'{suggest(p, program_names)}",
                )
            elif p in owner:
                self.report.err(
                    (*path, "programs", j),
                    f"program '{p}' already runs in task "
                    f"'{owner[p]}'; a program instance runs in one task",
                )
            if task:
                owner.setdefault(p, task)

    def build_instances(
        self, items: list[Any], tag_names: set[str], program_names: set[str]
    ) -> list[InstanceSpec]:
        out: list[InstanceSpec] = []
        seen: set[str] = set()
        for i, d in enumerate(items):
            path: YPath = ("instances", i)
            if self.report.is_bad(path):
                continue
            if d["name"] in seen:
                self.report.err((*path, "name"), f"instance '{d['name']}' is declared twice")
                continue
            seen.add(d["name"])
            prog = d.get("program", "")
            if prog and prog not in program_names:
                self.report.err(
                    (*path, "program"), f"no program named '{prog}'{suggest(prog, program_names)}"
                )
            ok = True
            for pin, tag in d["pins"].items():
                if tag not in tag_names:
                    self.report.err(
                        (*path, "pins", pin),
                        f"pin {pin}: no tag named '{tag}'{suggest(tag, tag_names)}",
                    )
                    ok = False
            if ok:
                out.append(
                    InstanceSpec(
                        d["name"],
                        d["type"],
                        prog,
                        d.get("description", ""),
                        tuple(d["pins"].items()),
                        self.report.where(path),
                    )
                )
        return out

    def build_io(self, d: dict[str, Any]) -> IoSpec | None:
        path: YPath = ("io",)
        if self.report.is_bad(path):
            return None
        name = d.get("driver", "none")
        try:
            cls = resolve_driver(name)
        except LookupError as exc:
            self.report.err((*path, "driver"), str(exc))
            return None
        params, errors = build_params(cls.Params, d.get("params") or {})
        for sub, msg in errors:
            self.report.err((*path, "params", *sub), msg, key=bool(sub))
        if errors:
            return None
        return IoSpec(name, cls, params, self.report.where(path))
