"""The task file model: header fields, the tree, and success criteria."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

from ..errors import SourcePos
from ..safety.limits import SafetySpec
from .base import NodeSpec, Spec


class TaskHeader(Spec):
    """Top-level keys of a task file (the tree and criteria are parsed separately)."""

    task: str = Field(..., pattern=r"^[A-Za-z_][A-Za-z0-9_\-]*$", description="Task name.")
    description: str = Field("", description="What the task does, for people.")
    scene: str | None = Field(None, description="Scene file, relative to the task file.")
    plugins: list[str] = Field(default_factory=list, description="Plugin files (Python) that register node kinds, relative to the task file.")
    include: list[str] = Field(default_factory=list, description="Files whose subtrees this task uses, relative to the task file.")
    subtrees: dict[str, Any] = Field(default_factory=dict, description="Named subtrees with parameters, used like node kinds.")
    safety: dict[str, Any] = Field(default_factory=dict, description="Safety limits; may only tighten the defaults.")
    tick_hz: float = Field(30.0, ge=1.0, le=240.0, description="Tree ticks per second of sim time.")
    max_sim_time_s: float = Field(120.0, gt=0, le=3600.0, description="Sim-time limit of one run (s).")
    blackboard: dict[str, Any] = Field(default_factory=dict, description="Initial blackboard values.")
    tree: Any = Field(..., description="The root node.")
    success: list[Any] = Field(default_factory=list, description="Success criteria, judged on ground truth.")


class LibraryHeader(Spec):
    """Top-level keys of a file listed under ``include:``: subtrees only."""

    description: str = Field("", description="What the subtrees are for, for people.")
    include: list[str] = Field(default_factory=list, description="Further files, relative to this one.")
    subtrees: dict[str, Any] = Field(default_factory=dict, description="Named subtrees with parameters.")


class CriterionUse(BaseModel):
    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    kind: str
    spec: BaseModel  # the criterion's model: bt_manip.Spec or any strict pydantic model of a plugin
    src: SourcePos | None = None
    path: str = ""


class TaskSpec(BaseModel):
    """A loaded, validated task. Built by :func:`bt_manip.load_task`."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    task: str
    description: str = ""
    file: str
    scene: str | None = None
    safety: SafetySpec = SafetySpec()
    tick_hz: float = 30.0
    max_sim_time_s: float = 120.0
    blackboard: dict[str, Any] = {}
    tree: NodeSpec
    success: tuple[CriterionUse, ...] = ()
    #: Plugin files loaded for this task (resolved paths).
    plugins: tuple[str, ...] = ()
    #: Files read to load the task: the task, then its includes.
    files: tuple[str, ...] = ()
    #: The subtrees the task can use, by name: description, params, signature, defined_at.
    subtrees: dict[str, dict] = {}

    _registry: Any = PrivateAttr(None)

    @property
    def registry(self):
        return self._registry
