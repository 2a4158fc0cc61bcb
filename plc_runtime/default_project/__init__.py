"""The default project, shipped inside the package so that ``plc-runtime run`` works from any
folder: the spray plant's project file (``hmi_tags.yaml``), the paper's (``paper.yaml``) and
their programs (``programs/``, found beside the project file like a user's own)."""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent
PROJECT_FILE = HERE / "hmi_tags.yaml"
PAPER_FILE = HERE / "paper.yaml"

__all__ = ["PAPER_FILE", "PROJECT_FILE", "portable_text"]


def portable_text(path: Path = PROJECT_FILE) -> str:
    """A default project file's text with its program classes named by their full module
    path, so that a copy of it (a test's or a benchmark's variant in another folder) loads
    without a ``programs/`` folder beside it."""
    return path.read_text(encoding="utf-8").replace(
        "class: spray_cascade:", "class: plc_runtime.default_project.programs.spray_cascade:"
    ).replace("class: paper_loop:", "class: plc_runtime.default_project.programs.paper_loop:")
