"""Run a node's pre- and post-conditions (:mod:`bt_assembly.tree.conditions`) around its tick.

The builder calls :func:`attach_conditions` on each node the tree file gave conditions; nodes
without any are left exactly as they were. The conditions wrap the node's own ``tick`` (the
generator its parent iterates) and ``terminate``, so they work on leaves, decorators and
composites alike and add no node to the tree (its paths and run logs stay the same):

- before a node starts (its status is not RUNNING): ``failure_if`` / ``success_if`` end it with
  that status, ``skip_if`` (or a false ``while``) skips it, all without ticking it;
- before each tick of a running node: a false ``while`` halts it (``stop``, so its
  ``terminate`` runs) and it returns FAILURE;
- after a tick that ends it: ``on_success`` / ``on_failure`` run.

A node skipped or ended by a condition was never initialised, so the ``terminate`` its parent
calls later (when it resets it) does not reach it. A condition that cannot be evaluated (a key
that is not set, ``"a" < 1``) is a fault of that node, as an exception in a behaviour is: a
``fault`` event and FAILURE.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import py_trees
from py_trees.common import Access, Status

from ..context import RunContext
from .conditions import ConditionError, Expression, Script, parse_condition


def attach_conditions(behaviour: py_trees.behaviour.Behaviour, conditions: dict[str, str],
                      path: str, context: RunContext, skipped_status: Status) -> None:
    """Make ``behaviour`` obey ``conditions`` (key -> text, parsed by the loader already).

    Args:
        skipped_status: what a skipped node reports to its parent (FAILURE under a selector,
            which then tries its next child; SUCCESS elsewhere).
    """
    parsed: dict[str, Expression | Script] = {k: parse_condition(k, v)
                                              for k, v in conditions.items()}
    reads = sorted({k for p in parsed.values() for k in p.reads})
    writes = sorted({k for p in parsed.values() if isinstance(p, Script) for k in p.writes})
    client = py_trees.blackboard.Client(name=f"{path} (conditions)")
    for key in writes:
        client.register_key(key=key, access=Access.WRITE)
    for key in reads:
        if key not in writes:
            client.register_key(key=key, access=Access.READ)
    tick, terminate = behaviour.tick, behaviour.terminate
    untouched = [False]  # ended by a condition: never initialised, so never terminated

    def values() -> dict[str, Any]:
        return {key: client.get(key) for key in reads if client.exists(key)}

    def holds(key: str) -> bool:
        expression = parsed[key]
        assert isinstance(expression, Expression)
        return expression.holds(values())

    def end(status: Status, message: str) -> Iterator[py_trees.behaviour.Behaviour]:
        untouched[0] = True
        behaviour.status = status
        behaviour.feedback_message = message
        yield behaviour

    def fault(error: ConditionError) -> Iterator[py_trees.behaviour.Behaviour]:
        context.record(path, "fault", f"condition: {error}", phase="condition",
                       error="ConditionError")
        if behaviour.status == Status.RUNNING:
            behaviour.stop(Status.INVALID)
        yield from end(Status.FAILURE, f"fault in a condition: {error}")

    def conditioned_tick() -> Iterator[py_trees.behaviour.Behaviour]:
        try:
            if behaviour.status != Status.RUNNING:
                for key, status in (("failure_if", Status.FAILURE),
                                    ("success_if", Status.SUCCESS)):
                    if key in parsed and holds(key):
                        yield from end(status, f"{key}: {conditions[key]}")
                        return
                reason = (f"skip_if {conditions['skip_if']}" if "skip_if" in parsed
                          and holds("skip_if") else
                          f"while {conditions['while']} is false" if "while" in parsed
                          and not holds("while") else None)
                if reason is not None:  # each condition evaluated once
                    yield from end(skipped_status, f"skipped: {reason}")
                    return
            elif "while" in parsed and not holds("while"):
                behaviour.stop(Status.INVALID)
                yield from end(Status.FAILURE, f"halted: while {conditions['while']} is false")
                return
        except ConditionError as error:
            yield from fault(error)
            return
        untouched[0] = False
        yield from tick()
        post = {Status.SUCCESS: "on_success", Status.FAILURE: "on_failure"}.get(
            behaviour.status)
        if post in parsed:
            script = parsed[post]
            assert isinstance(script, Script)
            try:
                script.run(values(), client.set)
            except ConditionError as error:
                context.record(path, "fault", f"condition: {error}", phase=post,
                               error="ConditionError")

    def conditioned_terminate(new_status: Status) -> None:
        if untouched[0]:
            untouched[0] = new_status != Status.INVALID and untouched[0]
            return
        terminate(new_status)

    behaviour.tick = conditioned_tick
    behaviour.terminate = conditioned_terminate
