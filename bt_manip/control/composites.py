"""Composites: ``sequence``, ``selector`` (fallback) and ``parallel``, on py_trees' own classes."""

from __future__ import annotations

from typing import Literal

import py_trees
from pydantic import Field

from ..spec.base import CompositeSpec


class SequenceSpec(CompositeSpec):
    """Tick children in order.

    SUCCESS when every child has succeeded; FAILURE as soon as one child fails; RUNNING while the
    current child runs. With ``memory: true`` (default) a running sequence resumes at the running
    child; with ``memory: false`` it is reactive and re-ticks from the first child every tick.
    """

    memory: bool = Field(True, description="Resume at the running child (true) or re-tick from the start (false).")


class SelectorSpec(CompositeSpec):
    """Fallback: tick children in order until one does not fail.

    SUCCESS as soon as a child succeeds; FAILURE when every child has failed; RUNNING while the
    current child runs. ``memory: true`` (default) resumes at the running child; ``memory: false``
    is reactive: higher-priority children are re-checked every tick.
    """

    memory: bool = Field(True, description="Resume at the running child (true) or re-check from the first (false).")


class ParallelSpec(CompositeSpec):
    """Tick every child each tick.

    ``policy: success_on_all``: SUCCESS when all children have succeeded; ``success_on_one``:
    SUCCESS when any child succeeds. FAILURE as soon as any child fails. RUNNING otherwise. With
    ``synchronise: true`` children that already succeeded are not ticked again.
    """

    policy: Literal["success_on_all", "success_on_one"] = "success_on_all"
    synchronise: bool = Field(True, description="Skip children that already succeeded (success_on_all only).")


def make_sequence(spec: SequenceSpec, ctx, children):
    return py_trees.composites.Sequence(ctx.name, memory=spec.memory, children=children)


def make_selector(spec: SelectorSpec, ctx, children):
    return py_trees.composites.Selector(ctx.name, memory=spec.memory, children=children)


def make_parallel(spec: ParallelSpec, ctx, children):
    if spec.policy == "success_on_all":
        policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=spec.synchronise)
    else:
        policy = py_trees.common.ParallelPolicy.SuccessOnOne()
    return py_trees.composites.Parallel(ctx.name, policy=policy, children=children)
