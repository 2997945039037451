"""Base class of leaf skills: the py_trees lifecycle, blackboard access, and failure reasons.

Lifecycle (py_trees ``Behaviour``): ``__init__`` stores the spec only; ``setup(plant=, clock=)``
connects to the plant; ``initialise()`` sends the goal; ``update()`` polls and returns at once;
``terminate()`` cancels when interrupted. A skill acts "at a distance", through the plant.

On FAILURE a skill leaves a reason code in :attr:`Skill.reason` (``NO_CONTACT``, ``IK_UNREACHABLE``,
...). Fallbacks, the report and the evaluation breakdown read it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import py_trees
from py_trees.common import Access, Status

if TYPE_CHECKING:  # pragma: no cover
    from ..context import NodeContext
    from ..plant.plant import Plant
    from ..spec.base import NodeSpec


class SetupError(RuntimeError):
    """A node cannot run in this configuration (for example a skill in a task without a scene)."""


class NoValue(KeyError):
    """A skill read a blackboard key that nothing has written yet; the skill fails with ``NO_VALUE``."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class Skill(py_trees.behaviour.Behaviour):
    """Base class for leaves. Subclasses implement :meth:`start` and :meth:`poll`."""

    #: Leaves that act on or sense the plant need one; pure-logic leaves do not.
    needs_plant: bool = True
    #: The failure reason codes this leaf can leave, in the order its docstring explains them:
    #: ``bt skills`` lists them and a selector's ``on_failure`` may name them. Each subclass
    #: declares its own (they are not inherited); one that declares none is read from its docstring.
    REASONS: ClassVar[tuple[str, ...] | None] = None

    def __init__(self, spec: "NodeSpec", ctx: "NodeContext"):
        super().__init__(name=ctx.name)
        self.spec = spec
        self.ctx = ctx
        self.reason: str | None = None
        self.plant: "Plant | None" = None
        self.clock = None
        self.bb = self.attach_blackboard_client(name=ctx.name)
        self._keys: dict[str, str] = {}
        for fname, key in spec.bb_reads().items():
            self._keys[fname] = ctx.bb_key(key)
            self.bb.register_key(key=self._keys[fname], access=Access.READ)
        for fname, key in spec.bb_writes().items():
            self._keys[fname] = ctx.bb_key(key)
            self.bb.register_key(key=self._keys[fname], access=Access.WRITE)

    # -- lifecycle -------------------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        self.plant = kwargs.get("plant")
        self.clock = kwargs.get("clock")
        if self.needs_plant and self.plant is None:
            raise SetupError(f"{self.ctx.path}: '{self.ctx.kind}' acts on the robot; the task needs a scene")

    def initialise(self) -> None:
        self.reason = None
        self.feedback_message = ""
        self._no_value: str | None = None
        try:
            self.start()
        except NoValue as exc:  # reported as a FAILURE by update(), on this same tick
            self._no_value = str(exc)

    def update(self) -> Status:
        if getattr(self, "_no_value", None):
            return self.fail("NO_VALUE", self._no_value)
        try:
            return self.poll()
        except NoValue as exc:
            return self.fail("NO_VALUE", str(exc))

    def terminate(self, new_status: Status) -> None:
        # Only a skill interrupted while it runs cancels. A finished skill is also stopped with
        # INVALID later (a selector with memory clears the children before its current one, a
        # sequence restarting clears the last round's) and must not cancel the motion a later
        # skill has started since.
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            self.cancel()

    # -- for subclasses ----------------------------------------------------------------------
    def start(self) -> None:
        """Send the goal (called once per activation)."""

    def poll(self) -> Status:  # pragma: no cover - every subclass overrides it
        raise NotImplementedError(type(self).__name__)

    def cancel(self) -> None:
        """Stop what :meth:`start` began (called when a running skill is interrupted)."""

    # -- helpers ---------------------------------------------------------------------------
    def now(self) -> float:
        return self.clock.now() if self.clock is not None else 0.0

    def active_now(self) -> float:
        """Sim time minus time spent in protective stops: what skills' own timeouts count."""
        return self.clock.active_now() if self.clock is not None else 0.0

    def read(self, field: str) -> Any:
        """The value of the key in ``field``; :class:`NoValue` (the skill fails with ``NO_VALUE``)
        when nothing has written it yet, as when the branch of a selector that writes it did not run."""
        key = self._keys[field]
        if not self.bb.exists(key):
            written = getattr(self.spec, field, None)
            shown = written if isinstance(written, str) else key.rsplit("/", 1)[-1]
            raise NoValue(f"blackboard key '{shown}' has not been written yet: {self.ctx.kind}.{field} reads it, "
                          "but no node that writes it has run (is it written in a branch that did not run?)")
        return self.bb.get(key)

    def write(self, field: str, value: Any) -> None:
        self.bb.set(self._keys[field], value, overwrite=True)

    def fail(self, reason: str, message: str) -> Status:
        self.reason = reason
        self.feedback_message = f"{reason}: {message}"
        self.ctx.record_failure(self, reason, message)
        return Status.FAILURE
