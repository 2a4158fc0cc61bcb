"""Binding a loaded project to a process image: each program's ``setup`` and the driver's
``bind``, with a failure reported as a ``ConfigIssue`` at the program's or the driver's line.

The scan engine binds this way when it is built; ``validate`` does the same against a scratch
image, so ``plc-runtime check`` finds a handle to an undeclared tag without building an
engine, opening retain files or starting servers.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from ..image.safestate import unowned_safe_tags
from ..image.tags import Layout, ProcessImage, Slot
from ..image.tagspec import TagSpec
from ..io import IODriver
from ..program.api import Program, TagBinder
from .model import ConfigError, ConfigIssue, PlcConfig, TaskSpec

__all__ = ["bind_driver", "bind_task", "check_safe_values", "validate"]

# what a program's setup or a driver's bind raises for a wrong tag name, type or parameter
BIND_ERRORS = (LookupError, TypeError, ValueError)


def bind_task(
    config: PlcConfig, task: TaskSpec, image: ProcessImage, issues: list[ConfigIssue]
) -> tuple[list[Program], dict[str, Slot]]:
    """Build and set up the task's programs; return them and the tags they write. A program
    whose setup fails is left out and reported in ``issues``."""
    programs: list[Program] = []
    written: dict[str, Slot] = {}
    for pname in task.programs:
        pspec = config.program(pname)
        binder = TagBinder(image, pname)
        try:
            prog = pspec.cls(pname, pspec.params)
            prog.setup(binder)
        except BIND_ERRORS as exc:
            issues.append(ConfigIssue(
                *pspec.where, f"program '{pname}': setup failed: {type(exc).__name__}: {exc}"
            ))
            continue
        programs.append(prog)
        written.update(binder.written)
    return programs, written


def bind_driver(
    config: PlcConfig, driver: IODriver, image: ProcessImage, issues: list[ConfigIssue]
) -> None:
    try:
        driver.bind(image)
    except BIND_ERRORS as exc:
        issues.append(ConfigIssue(
            *config.io.where, f"io: driver '{config.io.driver}' cannot bind: {exc}"
        ))


def check_safe_values(
    config: PlcConfig, specs: Mapping[str, TagSpec], written: Iterable[str],
    issues: list[ConfigIssue],
) -> None:
    """A ``safe`` value belongs to an output: refuse one on a tag no program writes."""
    if issues:  # a program that failed its setup wrote nothing: not a second error
        return
    for name in unowned_safe_tags(specs, written):
        issues.append(ConfigIssue(
            *config.tag_where.get(name, (str(config.path), 0, 0)),
            f"tag '{name}' declares a safe value but no program writes it; safe "
            "is the value an output takes in STOP and FAULT: remove it, or bind "
            "the tag with write=True in the program that drives it",
        ))


def validate(config: PlcConfig) -> None:
    """Bind every program and the I/O driver against a scratch image, as a run would.

    Raises ``ConfigError`` listing every failure. The driver is built with
    ``IODriver.for_check`` (a driver that opens hardware when built overrides it), bound
    and closed; nothing else is started.
    """
    layout = Layout(config.tags)
    image = ProcessImage(layout)
    issues: list[ConfigIssue] = []
    written: set[str] = set()
    for task in config.tasks:
        written.update(bind_task(config, task, image, issues)[1])
    driver = config.io.cls.for_check(config.io.params)
    try:
        bind_driver(config, driver, image, issues)
    finally:
        driver.close()
    check_safe_values(config, layout.specs, written, issues)
    if issues:
        raise ConfigError(issues)
