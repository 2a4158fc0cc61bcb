"""The loader's rules for the tag table: names, types, values in range, the Modbus map
(tables, addresses, overlaps) and OPC UA paths. The loader hands it the file's ``Reporter``;
it remembers where each tag was declared (``tag_where``) for later messages."""

from __future__ import annotations

from typing import Any

from ..image.iectypes import TYPE_INFO, IecType, ValueError_, check_value
from ..image.systags import RESERVED_PREFIXES
from ..image.tagspec import ModbusMap, TagSpec
from .model import ModbusSettings, Where
from .report import Reporter
from .yamlmarks import Path as YPath

__all__ = ["TagRules"]


class TagRules:
    def __init__(self, report: Reporter) -> None:
        self.report = report
        self.tag_where: dict[str, Where] = {}
        self.tag_paths: dict[str, YPath] = {}

    def build_tags(self, items: list[Any]) -> list[TagSpec]:
        out: list[TagSpec] = []
        seen: dict[str, int] = {}
        for i, d in enumerate(items):
            path: YPath = ("tags", i)
            if self.report.is_bad(path):
                continue
            name = d["name"]
            if name in seen:
                self.report.err(
                    (*path, "name"),
                    f"duplicate tag name '{name}' (first declared on "
                    f"line {self.report.marks.at(('tags', seen[name]))[0]})",
                )
                continue
            seen[name] = i
            if name.startswith(RESERVED_PREFIXES):
                self.report.err(
                    (*path, "name"),
                    f"'{name}': the prefixes plc. and task. are "
                    "reserved for the runtime's own tags",
                )
            spec = self.build_tag(d, path)  # its other problems are reported all the same
            if spec is not None and not self.report.is_bad((*path, "name")):
                out.append(spec)
                self.tag_where[name] = self.report.where(path)
                self.tag_paths[name] = path
        return out

    def build_tag(self, d: dict[str, Any], path: YPath) -> TagSpec | None:
        typ = IecType(d["type"])
        info = TYPE_INFO[typ]
        ok = True
        lo: float | None = None
        hi: float | None = None
        if "range" in d:
            if typ is IecType.BOOL:
                self.report.err((*path, "range"), "a BOOL takes no range")
                ok = False
            else:
                bounds = []
                for j, v in enumerate(d["range"]):
                    try:
                        bounds.append(check_value(typ, v))
                    except ValueError_ as exc:
                        self.report.err((*path, "range", j), f"range bound: {exc}")
                        ok = False
                if ok:
                    lo, hi = float(bounds[0]), float(bounds[1])
                    if lo > hi:
                        self.report.err(
                            (*path, "range"),
                            f"range low {d['range'][0]} is above high {d['range'][1]}; "
                            "write [low, high]",
                        )
                        ok = False
        if not ok:
            return None

        def value(key: str) -> bool | int | float | None:
            if key not in d:
                return None
            try:
                return check_value(typ, d[key], lo, hi)
            except ValueError_ as exc:
                self.report.err((*path, key), f"{key} value: {exc}")
                return None

        initial = value("initial")
        safe = value("safe")
        if ("initial" in d and initial is None) or ("safe" in d and safe is None):
            return None
        if initial is None:  # zero, or the range bound nearest to it
            zero: bool | int | float = False if typ is IecType.BOOL else 0
            if lo is not None and hi is not None and not lo <= 0 <= hi:
                zero = lo if lo > 0 else hi
                zero = float(zero) if typ.is_float else int(zero)
            initial = zero
        mb = None
        if "modbus" in d:
            table = d["modbus"]["table"]
            address = d["modbus"]["address"]
            mb = ModbusMap(table, address, info.registers if typ is not IecType.BOOL else 1)
            access = d.get("access", "read")
            mpath = (*path, "modbus", "table")
            if typ is IecType.BOOL and table not in ("coil", "discrete_input"):
                self.report.err(
                    mpath, f"a BOOL goes in coil (readwrite) or discrete_input (read), not {table}"
                )
            elif typ is not IecType.BOOL and table in ("coil", "discrete_input"):
                self.report.err(
                    mpath,
                    f"a {typ} needs registers: input_register (read) or "
                    f"holding_register (readwrite), not {table}",
                )
            elif access == "readwrite" and table in ("discrete_input", "input_register"):
                self.report.err(
                    mpath,
                    f"'{d['name']}' is readwrite but {table} is read-only for "
                    "Modbus clients; use "
                    + ("coil" if typ is IecType.BOOL else "holding_register"),
                )
            elif access == "read" and table in ("coil", "holding_register"):
                self.report.err(
                    mpath,
                    f"'{d['name']}' is read-only but {table} is writable by "
                    "Modbus clients; use "
                    + ("discrete_input" if typ is IecType.BOOL else "input_register")
                    + " (or make the tag access: readwrite)",
                )
            if mb.last > 65535:
                self.report.err(
                    (*path, "modbus", "address"),
                    f"{typ} at {address} takes "
                    f"{mb.count} registers and runs past the last address 65535",
                )
        opath = (d.get("opcua") or {}).get("path") or "/".join(d["name"].split("."))
        return TagSpec(
            name=d["name"],
            type=typ,
            unit=d.get("unit", ""),
            lo=lo,
            hi=hi,
            description=d.get("description", ""),
            access=d.get("access", "read"),
            retain=d.get("retain", False),
            initial=initial,
            safe=safe,
            modbus=mb,
            opcua_path=opath.strip("/"),
            history=d.get("history", False),
        )

    def check_modbus_map(self, tags: list[TagSpec], settings: ModbusSettings) -> None:
        tables: dict[str, list[TagSpec]] = {}
        for t in tags:
            if t.modbus is not None:
                key = t.modbus.table
                if settings.holding_mirror and key == "input_register":
                    key = "holding_register"  # the mirror shows input registers there too
                tables.setdefault(key, []).append(t)
        for members in tables.values():
            members.sort(key=lambda t: (t.modbus.address, t.system))  # type: ignore[union-attr]
            prev: TagSpec | None = None
            for t in members:
                m = t.modbus
                assert m is not None
                if prev is not None and prev.modbus is not None and m.address <= prev.modbus.last:
                    pm = prev.modbus
                    victim, other = (t, prev) if not t.system else (prev, t)
                    where = self.tag_paths.get(victim.name, ())
                    mirror = (
                        " (holding_mirror puts input registers there too)"
                        if (settings.holding_mirror and pm.table != m.table)
                        else ""
                    )
                    self.report.err(
                        (*where, "modbus", "address") if where else ("project",),
                        f"'{victim.name}' ({victim.modbus.table} "  # type: ignore[union-attr]
                        f"{victim.modbus.address}-{victim.modbus.last}) "  # type: ignore[union-attr]
                        f"overlaps '{other.name}' ({other.modbus.table} "  # type: ignore[union-attr]
                        f"{other.modbus.address}-{other.modbus.last}){mirror}; "  # type: ignore[union-attr]
                        f"a {t.type} takes {m.count} register(s)",
                    )
                if prev is None or m.last > (prev.modbus.last if prev.modbus else -1):
                    prev = t

    def check_opcua_paths(self, tags: list[TagSpec]) -> None:
        seen: dict[str, str] = {}
        for t in tags:
            if t.opcua_path in seen:
                where = self.tag_paths.get(t.name, ())
                self.report.err(
                    (*where, "opcua", "path"),
                    f"OPC UA path '{t.opcua_path}' is already used by '{seen[t.opcua_path]}'",
                )
            seen[t.opcua_path] = t.name
