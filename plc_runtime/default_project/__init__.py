"""The default project, shipped inside the package so that ``plc-runtime run`` works from any
folder: the spray plant's project file (``hmi_tags.yaml``), the paper's (``paper.yaml``) and
their programs (``programs/``, found beside the project file like a user's own)."""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
PROJECT_FILE = HERE / "hmi_tags.yaml"
PAPER_FILE = HERE / "paper.yaml"

__all__ = ["PAPER_FILE", "PROJECT_FILE"]
