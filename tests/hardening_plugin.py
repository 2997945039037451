"""Leaves that misbehave, for the hardening tests (loaded as a task plugin).

``hang``: RUNNING for ``after_ticks`` ticks, then its ``update()`` never returns (``how: spin`` a
busy Python loop, ``how: sleep`` one long ``time.sleep``); with ``seeds`` only in episodes of those
seeds (the plant's seed), SUCCESS at once in the others. ``setup_raises``: its ``setup()``
raises ``RuntimeError``. ``init_raises``: its ``initialise()`` raises ``ValueError``.
``stubborn``: its ``update()`` sleeps for good and swallows every exception, interruptions too.
"""

from __future__ import annotations

import time
from typing import Literal

from py_trees.common import Status
from pydantic import Field

from bt_manip.skills.base import Skill
from bt_manip.spec.base import NodeSpec


class HangSpec(NodeSpec):
    """RUNNING for ``after_ticks`` ticks, then a tick that never returns."""

    how: Literal["spin", "sleep"] = "spin"
    after_ticks: int = Field(3, ge=0)
    seeds: list[int] | None = None


class Hang(Skill):
    """Never SUCCESS or FAILURE: RUNNING, then stuck in ``update()``."""

    needs_plant = False

    def start(self) -> None:
        self.n = 0

    def poll(self) -> Status:
        if self.spec.seeds is not None and (self.plant is None or self.plant.seed not in self.spec.seeds):
            return Status.SUCCESS
        self.n += 1
        self.feedback_message = f"tick {self.n}"
        if self.n > self.spec.after_ticks:
            if self.spec.how == "sleep":
                time.sleep(1e9)
            while True:
                pass
        return Status.RUNNING


class SetupRaisesSpec(NodeSpec):
    """A node whose setup() raises."""


class SetupRaises(Skill):
    """Raises ``RuntimeError('no gripper driver')`` in ``setup()``; never ticks."""

    needs_plant = False

    def setup(self, **kwargs) -> None:
        super().setup(**kwargs)
        raise RuntimeError("no gripper driver")

    def poll(self) -> Status:
        return Status.SUCCESS


class InitRaisesSpec(NodeSpec):
    """A node whose initialise() raises."""


class InitRaises(Skill):
    """Raises ``ValueError('bad start')`` when it is first ticked."""

    needs_plant = False

    def initialise(self) -> None:
        raise ValueError("bad start")

    def poll(self) -> Status:
        return Status.SUCCESS


class StubbornSpec(NodeSpec):
    """A node that never gives way."""


class Stubborn(Skill):
    """Sleeps in ``update()`` forever, catching ``BaseException`` (KeyboardInterrupt included)."""

    needs_plant = False

    def poll(self) -> Status:
        while True:
            try:
                time.sleep(1e9)
            except BaseException:  # noqa: BLE001 - the misbehaviour under test
                pass


def register(registry):
    registry.register("hang", HangSpec, Hang)
    registry.register("setup_raises", SetupRaisesSpec, SetupRaises)
    registry.register("init_raises", InitRaisesSpec, InitRaises)
    registry.register("stubborn", StubbornSpec, Stubborn)
