"""The project file (``hmi_tags.yaml``): read, checked and frozen into a ``PlcConfig``.

``loader`` is the one readable sequence that turns a file into a ``PlcConfig`` or a
``ConfigError`` listing every problem; ``yamlmarks`` keeps each value's ``FILE:LINE:COL``;
``report`` collects the problems; ``schema`` is the JSON Schema (structure); ``tag_rules``
checks the tag table (names, types, ranges, Modbus map, OPC UA paths); ``model`` holds the
frozen objects. ``binding`` binds the programs and the driver to an image: the engine does it
at start, and ``validate(config)`` does it against a scratch image for ``plc-runtime check``.

Rule: this floor imports :mod:`plc_runtime.image`, :mod:`plc_runtime.program` and the
driver registry of :mod:`plc_runtime.io`, never the scan core, the runners or comm.
"""

from .binding import validate
from .loader import ConfigError, ConfigIssue, PlcConfig, load, loads, with_overrides

__all__ = ["ConfigError", "ConfigIssue", "PlcConfig", "load", "loads", "validate", "with_overrides"]
