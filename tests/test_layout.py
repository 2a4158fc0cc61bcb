"""The package's floors: every import of a plc_runtime module runs down a floor, never up.

Read from the source with ``ast`` (function-level imports count too), so a new module that
imports back up is refused here before it makes a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "plc_runtime"

# what each sub-package may import from plc_runtime besides itself
ALLOWED: dict[str, set[str]] = {
    "image": set(),
    "blocks": set(),
    # the default project's programs stand on the blocks, the programs API and (the paper
    # loop) the paper's PID rule
    "default_project": {"image", "blocks", "program", "tuning"},
    "program": {"image", "blocks"},  # ST programs instantiate the blocks (program.st.fblib)
    "io": {"image", "program"},
    "project": {"image", "program", "io"},
    "scan": {"image", "program", "io", "project"},
    "comm": {"image", "program", "project"},
    "runner": {"image", "program", "io", "project", "scan", "comm"},
    "testing": {"image", "program", "io", "project", "scan"},
    "reports": {"image", "program", "io", "project", "scan", "testing", "default_project"},
    "tuning": {"blocks"},  # the paper's PID rule and the batch search of fuzzy factors
}
TOP = {"commands", "cli", "__init__", "__main__"}  # the command line may import anything


def _imports(path: Path, root: Path = PKG) -> set[str]:
    """The plc_runtime sub-packages that the module at ``path`` (inside ``root``) imports."""
    rel = path.relative_to(root).with_suffix("").parts
    pkg = ["plc_runtime", *rel[:-1]]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                target = base + (node.module.split(".") if node.module else [])
            else:
                target = (node.module or "").split(".")
            if target[0] == "plc_runtime" and len(target) > 1:
                out.add(target[1])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "plc_runtime" and len(parts) > 1:
                    out.add(parts[1])
    return out


def test_every_import_runs_down_a_floor() -> None:
    wrong = []
    seen = set()
    for path in sorted(PKG.rglob("*.py")):
        floor = path.relative_to(PKG).parts[0].removesuffix(".py")
        if floor in TOP:
            continue
        seen.add(floor)
        assert floor in ALLOWED, f"{path}: sub-package '{floor}' has no floor in ALLOWED"
        for target in _imports(path) - {floor}:
            if target not in ALLOWED[floor]:
                wrong.append(f"{path.relative_to(PKG.parent)} imports plc_runtime.{target}")
    assert not wrong, "imports that run up a floor:\n" + "\n".join(wrong)
    assert seen == set(ALLOWED), seen ^ set(ALLOWED)


def test_the_check_finds_an_upward_import(tmp_path: Path) -> None:
    root = tmp_path / "plc_runtime"
    fake = root / "image" / "x.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(
        "from ..scan.engine import ScanEngine\n"
        "from . import tags\n"
        "def f():\n    import plc_runtime.comm.modbus\n"
    )
    assert _imports(fake, root) == {"scan", "image", "comm"}
