"""The tag table as documentation: ``plc-runtime tags --format table|csv|md``."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence

from .tagspec import TagSpec

CSV_COLUMNS = (
    "name",
    "type",
    "unit",
    "access",
    "retain",
    "modbus_table",
    "modbus_address",
    "modbus_count",
    "opcua_nodeid",
    "description",
)


def rows(tags: Sequence[TagSpec], ns_index: int = 2) -> list[dict[str, str]]:
    out = []
    for t in tags:
        out.append(
            {
                "name": t.name,
                "type": t.type.value,
                "unit": t.unit,
                "access": t.access,
                "retain": "true" if t.retain else "false",
                "modbus_table": t.modbus.table if t.modbus else "",
                "modbus_address": str(t.modbus.address) if t.modbus else "",
                "modbus_count": str(t.modbus.count) if t.modbus else "",
                "opcua_nodeid": f"ns={ns_index};s={t.opcua_nodeid}",
                "description": t.description,
            }
        )
    return out


def to_csv(tags: Sequence[TagSpec]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows(tags))
    return buf.getvalue()


def to_markdown(tags: Sequence[TagSpec]) -> str:
    head = (
        "Tag",
        "Type",
        "Unit",
        "Range",
        "Access",
        "Retain",
        "Modbus",
        "OPC UA NodeId",
        "Description",
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for t, r in zip(tags, rows(tags), strict=True):
        mb = (
            (
                f"{r['modbus_table']} {r['modbus_address']}"
                + (f"..{t.modbus.last}" if t.modbus and t.modbus.count > 1 else "")
            )
            if t.modbus
            else ""
        )
        rng = f"{_n(t.lo)}..{_n(t.hi)}" if t.lo is not None else ""
        cells = (
            f"`{t.name}`",
            r["type"],
            r["unit"],
            rng,
            r["access"],
            "yes" if t.retain else "",
            mb,
            f"`{r['opcua_nodeid']}`",
            r["description"].replace("|", "\\|"),
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def to_table(tags: Sequence[TagSpec]) -> str:
    cols = ("name", "type", "unit", "access", "modbus_table", "modbus_address", "description")
    data = [[r[c] for c in cols] for r in rows(tags)]
    widths = [
        max(len(c), *(len(d[i]) for d in data)) if data else len(c) for i, c in enumerate(cols)
    ]
    widths[-1] = min(widths[-1], 50)

    def fmt(cells: Sequence[str]) -> str:
        return "  ".join(c[:w].ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()

    return "\n".join([fmt(cols), fmt(["-" * w for w in widths]), *(fmt(d) for d in data)]) + "\n"


def _n(v: float | None) -> str:
    if v is None:
        return ""
    return str(int(v)) if float(v).is_integer() else f"{v:g}"
