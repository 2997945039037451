"""The built-in node kinds and criteria, registered through the public registry calls, and the
default registry that holds them."""

from __future__ import annotations

from . import criteria
from .conditions import check, human_clear, object_in_gripper, wait_until
from .control import composites as comp
from .control import decorators as deco
from .control import for_each, guard, logic, subtree
from .registry import Registry
from .skills import (
    approach,
    close_gripper,
    detect_object,
    detect_objects,
    handover,
    lift,
    move_home,
    open_gripper,
    place,
    plan_grasp,
    plan_place,
    push,
    reset_estop,
    retreat,
    transport,
)
from .spec.subtrees import SubtreeUseSpec


def register_builtins(reg: Registry) -> None:
    reg.current_source = "builtin"
    # control flow
    reg.register("sequence", comp.SequenceSpec, comp.make_sequence)
    reg.register("selector", comp.SelectorSpec, comp.make_selector)
    reg.register("parallel", comp.ParallelSpec, comp.make_parallel)
    reg.register("retry", deco.RetrySpec, deco.make_retry)
    reg.register("timeout", deco.TimeoutSpec, deco.make_timeout)
    reg.register("inverter", deco.InverterSpec, deco.make_inverter)
    reg.register("repeat", deco.RepeatSpec, deco.make_repeat)
    reg.register("force_success", deco.ForceSuccessSpec, deco.make_force_success)
    reg.register("force_failure", deco.ForceFailureSpec, deco.make_force_failure)
    reg.register("guard", guard.GuardSpec, guard.make_guard)
    reg.register("for_each", for_each.ForEachSpec, for_each.make_for_each)
    reg.register("subtree", SubtreeUseSpec, subtree.make_subtree)
    reg.register("success", logic.SuccessSpec, logic.Success)
    reg.register("failure", logic.FailureSpec, logic.Failure)
    reg.register("running", logic.RunningSpec, logic.Running)
    reg.register("set_value", logic.SetValueSpec, logic.SetValue)
    # conditions
    reg.register("object_in_gripper", object_in_gripper.ObjectInGripperSpec, object_in_gripper.ObjectInGripper)
    reg.register("human_clear", human_clear.HumanClearSpec, human_clear.HumanClear)
    reg.register("check", check.CheckSpec, check.Check)
    reg.register("wait_until", wait_until.WaitUntilSpec, wait_until.make_wait_until)
    # skills
    reg.register("detect_object", detect_object.DetectObjectSpec, detect_object.DetectObject)
    reg.register("detect_objects", detect_objects.DetectObjectsSpec, detect_objects.DetectObjects)
    reg.register("plan_grasp", plan_grasp.PlanGraspSpec, plan_grasp.PlanGrasp)
    reg.register("plan_place", plan_place.PlanPlaceSpec, plan_place.PlanPlace)
    reg.register("approach", approach.ApproachSpec, approach.Approach, motion=True)
    reg.register("close_gripper", close_gripper.CloseGripperSpec, close_gripper.CloseGripper, motion=True)
    reg.register("open_gripper", open_gripper.OpenGripperSpec, open_gripper.OpenGripper, motion=True)
    reg.register("lift", lift.LiftSpec, lift.Lift, motion=True)
    reg.register("retreat", retreat.RetreatSpec, retreat.Retreat, motion=True)
    reg.register("transport", transport.TransportSpec, transport.Transport, motion=True)
    reg.register("place", place.PlaceSpec, place.Place, motion=True)
    reg.register("move_home", move_home.MoveHomeSpec, move_home.MoveHome, motion=True)
    reg.register("handover", handover.HandoverSpec, handover.Handover, motion=True)
    reg.register("push", push.PushSpec, push.Push, motion=True)
    reg.register("reset_estop", reset_estop.ResetEstopSpec, reset_estop.ResetEstop)
    # success criteria
    reg.register_criterion("object_lifted", criteria.ObjectLiftedSpec, criteria.object_lifted)
    reg.register_criterion("object_at", criteria.ObjectAtSpec, criteria.object_at)
    reg.register_criterion("object_on", criteria.ObjectOnSpec, criteria.object_on)
    reg.register_criterion("handed_over", criteria.HandedOverSpec, criteria.handed_over)
    reg.register_criterion("all_in_container", criteria.AllInContainerSpec, criteria.all_in_container)


def default_registry() -> Registry:
    """A registry holding every built-in node kind and criterion."""
    reg = Registry()
    register_builtins(reg)
    return reg
