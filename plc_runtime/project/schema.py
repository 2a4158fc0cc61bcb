"""The JSON Schema of the project file (``hmi_tags.yaml``).

It serves twice: ``plc-runtime schema`` prints it for editors (YAML language servers read
JSON Schema), and ``config.load`` checks the structure against it (unknown keys, wrong
types, bad enum values) before the semantic checks. Keep the descriptions useful: editors
show them as hover help.
"""

from __future__ import annotations

from typing import Any

from ..image.iectypes import IecType

TAG_NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$"
IDENT_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*$"
MODBUS_TABLES = ("coil", "discrete_input", "input_register", "holding_register")
SECURITY_MODES = ("none", "basic256sha256_sign_encrypt")
ROLES = ("viewer", "operator", "engineer")
# the block types an instance may be (``instances[].type``): the function blocks of
# plc_runtime.blocks, by class name; PID_Compact is S7's name of PIDCompact. The OPC UA server
# shows the type as the instance's BlockType, and gives the PID types their methods
# (StartPretuning, StartFineTuning, SetMode, AcknowledgeError): a misspelt type would
# silently lose them, so an unknown one is refused at load.
PID_BLOCK_TYPES = ("PIDCompact", "PID_Compact")
BLOCK_TYPES = (
    *PID_BLOCK_TYPES, "FuzzyPID",
    "TON", "TOF", "TP", "R_TRIG", "F_TRIG", "SR", "RS", "CTU", "CTD", "CTUD",
    "LIMIT", "NORM_X", "SCALE_X", "PT1", "RAMP",
)

_value = {"type": ["number", "boolean", "string"]}


def _obj(props: dict[str, Any], required: tuple[str, ...] = (), desc: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "object",
        "additionalProperties": False,
        "properties": props,
    }
    if required:
        out["required"] = list(required)
    if desc:
        out["description"] = desc
    return out


def _int(lo: int | None = None, hi: int | None = None, desc: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "integer"}
    if lo is not None:
        out["minimum"] = lo
    if hi is not None:
        out["maximum"] = hi
    if desc:
        out["description"] = desc
    return out


def _str(desc: str = "", **extra: Any) -> dict[str, Any]:
    return {"type": "string", "description": desc, **extra}


def _bool(desc: str = "") -> dict[str, Any]:
    return {"type": "boolean", "description": desc}


TAG_SCHEMA = _obj(
    {
        "name": _str("Dotted tag name, e.g. spray.flow_sp", pattern=TAG_NAME_PATTERN),
        "type": {"enum": [t.value for t in IecType], "description": "IEC 61131-3 type"},
        "unit": _str("Engineering unit, e.g. L/min, bar, %"),
        "range": {
            "type": "array",
            "items": {"type": ["number", "string"]},
            "minItems": 2,
            "maxItems": 2,
            "description": "[low, high] engineering range; client writes outside it are refused",
        },
        "description": _str("What the tag means, shown to SCADA clients"),
        "access": {"enum": ["read", "readwrite"], "description": "for clients; default read"},
        "retain": _bool("Keep the value across restarts (retentive memory)"),
        "initial": {**_value, "description": "Value at cold start (default 0 / FALSE)"},
        "safe": {**_value, "description": "Value this output takes in STOP and FAULT"},
        "history": _bool("Historize over OPC UA (HistoryRead)"),
        "modbus": _obj(
            {
                "table": {"enum": list(MODBUS_TABLES)},
                "address": _int(0, 65535, "0-based address in the table"),
            },
            required=("table", "address"),
            desc="Where Modbus clients find the tag",
        ),
        "opcua": _obj(
            {"path": _str("Browse path below the PLC object, folders separated by '/'")},
            desc="OPC UA placement (default: folders from the dotted name)",
        ),
    },
    required=("name", "type"),
)

TASK_SCHEMA = _obj(
    {
        "name": _str("Task name", pattern=IDENT_PATTERN),
        "interval_ms": {"type": "number", "exclusiveMinimum": 0, "description": "cycle time"},
        "programs": {"type": "array", "items": {"type": "string"}},
        "watchdog_ms": {
            "type": "number",
            "exclusiveMinimum": 0,
            "description": "a program running longer puts the task in FAULT "
            "(default max(150, interval_ms))",
        },
        "overrun": {
            "enum": ["skip", "catch_up"],
            "description": "skip: missed cycles are skipped and counted (default); "
            "catch_up: missed cycles run back to back",
        },
        "priority": _int(0, 100, "lower runs first when two tasks are due together"),
    },
    required=("name", "interval_ms"),
)

PROGRAM_SCHEMA = _obj(
    {
        "name": _str("Instance name, referenced by tasks", pattern=IDENT_PATTERN),
        "class": _str(
            "module:Class; the module is looked up in programs/ beside this file first, "
            "then among installed modules, e.g. spray_cascade:SprayCascade"
        ),
        "params": {"type": "object", "description": "passed to the program's Params"},
        "source": _str("a Structured Text file (relative to this file), e.g. st/demo.st; "
                       "instead of class"),
        "pou": _str("the PROGRAM of the ST source (optional when it has one)"),
        "pins": {
            "type": "object",
            "additionalProperties": {"type": "string"},
            "description": "ST variable -> tag: VAR_INPUT read at the start of the scan, "
            "VAR_OUTPUT written at the end (an output: safe values in STOP and FAULT)",
        },
    },
    required=("name",),
)

USER_SCHEMA = _obj(
    {
        "name": _str("Login name", pattern=IDENT_PATTERN),
        "role": {"enum": list(ROLES)},
        "password_hash": _str("written by `plc-runtime user add`; never a plain password"),
    },
    required=("name", "role", "password_hash"),
)

INSTANCE_SCHEMA = _obj(
    {
        "name": _str("Instance name, e.g. pressure_pid", pattern=IDENT_PATTERN),
        "type": {
            "enum": list(BLOCK_TYPES),
            "description": "Block type shown to clients (PID types get the PID methods)",
        },
        "program": _str("The program that owns the instance"),
        "description": _str(),
        "pins": {
            "type": "object",
            "additionalProperties": {"type": "string"},
            "description": "pin name (Setpoint, Input, Output, State, ErrorBits, Mode, "
            "ModeActivate, ...) -> tag name",
        },
    },
    required=("name", "type", "pins"),
    desc="A function-block instance made visible to clients (an OPC UA object whose "
    "variables are the tags of its pins)",
)

SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://plc-runtime.invalid/hmi_tags.schema.json",
    "title": "plc-runtime project file (hmi_tags.yaml)",
    **_obj(
        {
            "project": _obj(
                {
                    "name": _str("Project name"),
                    "description": _str(),
                    "data_dir": _str(
                        "Folder for retain files, certificates, history "
                        "(relative to this file; default .plc-data)"
                    ),
                    "retain_interval_ms": _int(10, 3_600_000, "retain flush interval"),
                    "system_tags": _obj(
                        {
                            "modbus_register_base": _int(0, 65535, "diagnostics, input regs"),
                            "modbus_coil_base": _int(0, 65535, "command bits, coils"),
                        }
                    ),
                }
            ),
            "io": _obj(
                {
                    "driver": _str("I/O driver: none, stub or sim"),
                    "params": {"type": "object"},
                }
            ),
            "tasks": {"type": "array", "items": TASK_SCHEMA, "minItems": 1},
            "programs": {"type": "array", "items": PROGRAM_SCHEMA},
            "comm": _obj(
                {
                    "write_timeout_ms": {
                        "type": "number",
                        "exclusiveMinimum": 0,
                        "description": "how long a client write may wait for the engine to "
                        "latch it before it is refused (default: 500 ms, or 3 cycles of "
                        "the fastest task if that is longer)",
                    },
                    "modbus": _obj(
                        {
                            "enabled": _bool(),
                            "host": _str("listen address (default 127.0.0.1)"),
                            "port": _int(0, 65535, "default 5020; 0 picks a free port"),
                            "unit_id": _int(0, 255),
                            "word_order": {
                                "enum": ["big", "little"],
                                "description": "big: high word first (default)",
                            },
                            "max_connections": _int(1, 1000),
                            "idle_timeout_s": {"type": "number", "exclusiveMinimum": 0},
                            "read_only": _bool("refuse every client write"),
                            "holding_mirror": _bool(
                                "also show read-only tags in holding registers "
                                "(at the same address) for FC3-only clients"
                            ),
                        }
                    ),
                    "mqtt": _obj(
                        {
                            "enabled": _bool("run the Sparkplug B edge node (default false)"),
                            "broker": _str("mqtt://HOST:PORT, e.g. mqtt://127.0.0.1:1883"),
                            "username": _str(),
                            "password_env": _str(
                                "name of the environment variable that holds the password "
                                "(never the password itself)", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$"
                            ),
                            "group_id": _str("Sparkplug group id", pattern=r"^[^/+#]+$"),
                            "edge_node_id": _str(
                                "Sparkplug edge node id (default: the project name)",
                                pattern=r"^[^/+#]+$",
                            ),
                            "device_id": _str("Sparkplug device id", pattern=r"^[^/+#]+$"),
                            "publish_period_ms": {
                                "type": "number", "minimum": 10,
                                "description": "how often changes are sent (DDATA), default 100",
                            },
                            "deadband": {
                                "oneOf": [
                                    {"type": "number", "minimum": 0},
                                    {"type": "object",
                                     "additionalProperties": {"type": "number", "minimum": 0}},
                                ],
                                "description": "a change smaller than this is not sent: one "
                                "number for every tag, or tag name -> number (key 'default' "
                                "for the rest)",
                            },
                            "accept_commands": {
                                "oneOf": [
                                    {"type": "boolean"},
                                    {"type": "array", "items": {"type": "string"}},
                                ],
                                "description": "DCMD writes: false (default, none), true "
                                "(every readwrite tag) or a list of readwrite tag names",
                            },
                        }
                    ),
                    "opcua": _obj(
                        {
                            "enabled": _bool(),
                            "endpoint": _str("e.g. opc.tcp://127.0.0.1:4840/plc"),
                            "namespace": _str("namespace URI"),
                            "security": {
                                "type": "array",
                                "items": {"enum": list(SECURITY_MODES)},
                                "minItems": 1,
                            },
                            "certificate": _str(
                                "PEM/DER certificate (default: made at first start in data_dir)"
                            ),
                            "private_key": _str(),
                            "trusted_clients": _str(
                                "folder of trusted client certificates (DER or PEM): when "
                                "given, a secure session needs a client certificate from it"
                            ),
                            "anonymous": {
                                # YAML 1.1 reads a bare `off` as false
                                "enum": ["read", "off", False],
                                "description": "read: anonymous sessions may browse and read; "
                                "off: only users may log in",
                            },
                            "users": {"type": "array", "items": USER_SCHEMA},
                            "history_period_s": {"type": "number", "exclusiveMinimum": 0},
                        }
                    ),
                    "web": _obj(
                        {
                            "enabled": _bool("serve the operator web HMI (default true)"),
                            "host": _str("listen address (default 127.0.0.1)"),
                            "port": _int(0, 65535, "default 8080; 0 picks a free port"),
                            "certificate": _str("PEM certificate: serve HTTPS (with private_key)"),
                            "private_key": _str("PEM private key of the certificate"),
                        }
                    ),
                }
            ),
            "instances": {"type": "array", "items": INSTANCE_SCHEMA},
            "tags": {"type": "array", "items": TAG_SCHEMA},
        },
        required=("tasks", "tags"),
    ),
}
