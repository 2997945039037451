"""``check``: compare a blackboard value with a constant."""

from __future__ import annotations

import operator
from typing import Any, ClassVar, Literal

from py_trees.common import Status
from pydantic import Field, model_validator

from ..skills.base import Skill
from ..spec.base import BBRead, NodeSpec

_OPS = {
    "eq": (operator.eq, "=="), "ne": (operator.ne, "!="), "lt": (operator.lt, "<"), "le": (operator.le, "<="),
    "gt": (operator.gt, ">"), "ge": (operator.ge, ">="), "in": (lambda a, b: a in b, "in"),
}
_ORDERED = ("lt", "le", "gt", "ge")


def _kind(v: Any) -> str:
    """A coarse type for comparisons: 'bool', 'number', 'str', 'null', 'list' or the class name."""
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "str"
    if v is None:
        return "null"
    if isinstance(v, (list, tuple)):
        return "list"
    return type(v).__name__


class CheckSpec(NodeSpec):
    """Compare the value at ``key`` with ``value`` using ``op``."""

    key: BBRead = Field(..., description="Blackboard key whose value is compared.")
    op: Literal["eq", "ne", "lt", "le", "gt", "ge", "in"] = Field(
        "eq", description="eq, ne, lt, le, gt, ge (key op value), or in (key's value is one of the list value).")
    value: Any = Field(..., description="A number, string, true/false, null, or (for 'in') a list of them.")
    reason: str = Field("CHECK_FAILED", pattern=r"^[A-Z][A-Z0-9_]*$",
                        description="Failure reason when the comparison is false.")

    @model_validator(mode="after")
    def _types(self) -> "CheckSpec":
        k = _kind(self.value)
        if self.op == "in":
            if k != "list":
                raise ValueError(f"op 'in' needs a list value (got {self.value!r})")
            bad = [v for v in self.value if _kind(v) not in ("bool", "number", "str", "null")]
            if bad:
                raise ValueError(f"the list of op 'in' holds plain values only (got {bad[0]!r})")
        elif k not in ("bool", "number", "str", "null"):
            raise ValueError(f"value must be a number, string, true/false or null for op '{self.op}' (got {self.value!r})")
        if self.op in _ORDERED and k not in ("number", "str"):
            raise ValueError(f"op '{self.op}' orders numbers or strings (got {self.value!r})")
        return self

    def cross_check(self, task):
        key = self.bb_reads()["key"]
        writers = task.writers.get(key, [])
        if writers and all(k == "set_value" for k in writers):
            return self._against_literals(key, task)
        if key not in task.initial or key in task.writers:
            return []  # written while the tree runs: checked when it is compared
        got = task.initial[key]
        gk, vk = _kind(got), _kind(self.value)
        if self.op == "in":
            kinds = {_kind(v) for v in self.value}
            if gk not in kinds:
                return [("value", f"'{self.key}' starts as {got!r} ({gk}) and nothing writes it; "
                                  f"the list holds only {', '.join(sorted(kinds))}: the check can never hold")]
            return []
        if self.op in _ORDERED and gk != vk:
            return [("value", f"'{self.key}' starts as {got!r} ({gk}) and nothing writes it; it cannot be "
                              f"ordered against {self.value!r} ({vk})")]
        if gk != vk and "null" not in (gk, vk):
            return [("value", f"'{self.key}' starts as {got!r} ({gk}) and nothing writes it; comparing it with "
                              f"{self.value!r} ({vk}) with '{self.op}' is always {'false' if self.op == 'eq' else 'true'}")]
        return []

    def _against_literals(self, key: str, task) -> list[tuple[str, str]]:
        """The key is written only by set_value nodes (and maybe the task's blackboard): the values
        it can hold are known, so a comparison that none of them can make is an error now."""
        vals = list(task.literals.get(key, [])) + ([task.initial[key]] if key in task.initial else [])
        kinds, vk = {_kind(v) for v in vals}, _kind(self.value)
        shown = ", ".join(repr(v) for v in vals)
        by = "set_value and the task blackboard" if key in task.initial else "set_value"
        where = f"'{self.key}' only ever holds {shown} ({by})"
        if self.op == "in":
            inside = {_kind(v) for v in self.value}
            if not kinds & inside:
                return [("value", f"{where}; the list holds only {', '.join(sorted(inside))}: "
                                  "the check can never hold")]
        elif self.op in _ORDERED:
            if vk not in kinds:
                return [("value", f"{where}; none of it can be ordered against {self.value!r} ({vk})")]
        elif vk not in kinds and "null" not in kinds | {vk}:
            return [("value", f"{where}; comparing it with {self.value!r} ({vk}) with '{self.op}' is always "
                              f"{'false' if self.op == 'eq' else 'true'}")]
        return []


class Check(Skill):
    """``key op value`` on the blackboard's current value.

    SUCCESS when the comparison holds; FAILURE with ``reason`` (default ``CHECK_FAILED``) when it
    does not, ``TYPE_MISMATCH`` when the two cannot be compared, ``NO_VALUE`` when nothing has
    written the key yet (a branch that would have written it did not run). Never RUNNING.
    """

    REASONS: ClassVar[tuple[str, ...]] = ("CHECK_FAILED", "TYPE_MISMATCH", "NO_VALUE")

    needs_plant = False

    def poll(self) -> Status:
        fn, sym = _OPS[self.spec.op]
        try:
            got = self.read("key")
        except KeyError as exc:
            return self.fail("NO_VALUE", str(exc).strip("'\""))
        text = f"{self.spec.key} = {got!r} {sym} {self.spec.value!r}"
        try:
            ok = bool(fn(got, self.spec.value))
        except TypeError as exc:
            return self.fail("TYPE_MISMATCH", f"cannot compare {text}: {exc}")
        if ok:
            self.feedback_message = f"{text}: true"
            return Status.SUCCESS
        return self.fail(self.spec.reason, f"{text}: false")
