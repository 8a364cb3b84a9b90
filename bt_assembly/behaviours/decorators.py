"""Decorator node types: one child, whose status they transform.

Most map directly to :mod:`py_trees.decorators`. ``timeout`` counts *simulated* time from the
run's clock (py_trees' own Timeout uses the wall clock, which would make a simulated run depend
on the speed of the machine). ``eternal_guard`` re-checks a condition subtree before every tick
of its child, built as py_trees recommends: a sequence without memory over condition and child.
"""

from __future__ import annotations

from collections.abc import Callable

import py_trees
from py_trees.common import Status

from ..context import SimClock
from ..vocabulary.catalogue import BuildRequest, NodeKind, NodeType
from ..vocabulary.params import MAX_DURATION_S, Param

_CHILD = Param("child", "node", "The decorated child node.")


class SimulatedTimeout(py_trees.decorators.Decorator):
    """Fail a child that is still running after ``duration_s`` of simulated time.

    Args:
        name: the node's name.
        child: the decorated child.
        duration_s: simulated seconds the child may run.
        clock: the run's simulated clock.
    """

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, duration_s: float,
                 clock: SimClock):
        super().__init__(name=name, child=child)
        self.duration_s = duration_s
        self.clock = clock
        self.deadline_s = 0.0

    def initialise(self) -> None:
        self.deadline_s = self.clock.time_s + self.duration_s
        self.feedback_message = ""

    def update(self) -> Status:
        if self.decorated.status == Status.RUNNING and self.clock.time_s >= self.deadline_s:
            self.feedback_message = f"timed out after {self.duration_s:g} s"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        return self.decorated.status


def _with(name: str, make: Callable[[BuildRequest], py_trees.behaviour.Behaviour],
          params: tuple[Param, ...], description: str) -> NodeType:
    return NodeType(name=name, kind=NodeKind.DECORATOR, build=make, params=(*params, _CHILD),
                    description=description)


def _simple(name: str, cls: type, description: str) -> NodeType:
    """A decorator with no parameter of its own, made by ``cls(name=..., child=...)``."""
    return _with(name, lambda r: cls(name=r.name, child=r.children[0]), (), description)


def _eternal_guard(request: BuildRequest) -> py_trees.behaviour.Behaviour:
    condition = request.child_params["condition"][0]
    child = request.child_params["child"][0]
    return py_trees.composites.Sequence(name=request.name, memory=False,
                                        children=[condition, child])


RETRY = _with(
    "retry",
    lambda r: py_trees.decorators.Retry(name=r.name, child=r.children[0],
                                        num_failures=r.params["num_failures"]),
    (Param("num_failures", "int", "Failures allowed before the retry itself fails.", default=3,
           minimum=1, blackboard=False),),
    """Re-run a failing child.

    - A child FAILURE becomes RUNNING (the child restarts next tick) until it has failed
      ``num_failures`` times; then FAILURE.
    - SUCCESS and RUNNING pass through.

    .. code-block:: yaml

        - retry: {num_failures: 3, child: detect_blocks}
    """,
)

REPEAT = _with(
    "repeat",
    lambda r: py_trees.decorators.Repeat(name=r.name, child=r.children[0],
                                         num_success=r.params["num_success"]),
    (Param("num_success", "int", "Successes needed (-1 repeats forever).", default=-1,
           minimum=-1, blackboard=False),),
    """Re-run a succeeding child.

    - A child SUCCESS becomes RUNNING until it has succeeded ``num_success`` times; then
      SUCCESS. With -1 it never succeeds.
    - FAILURE passes through at once.
    """,
)

TIMEOUT = _with(
    "timeout",
    lambda r: SimulatedTimeout(name=r.name, child=r.children[0],
                               duration_s=r.params["seconds"], clock=r.context.clock),
    (Param("seconds", "float", "Simulated seconds the child may stay RUNNING.", minimum=0.0,
           maximum=MAX_DURATION_S, blackboard=False),),
    """Fail a child that runs too long, in simulated time.

    - FAILURE (and the child is stopped) when the child is still RUNNING ``seconds`` after it
      started.
    - Otherwise the child's status.

    .. code-block:: yaml

        - timeout: {seconds: 20.0, child: push}
    """,
)

ONE_SHOT = _with(
    "one_shot",
    lambda r: py_trees.decorators.OneShot(
        name=r.name, child=r.children[0],
        policy=py_trees.common.OneShotPolicy[r.params["policy"].upper()],
    ),
    (Param("policy", "str", "Which outcome is final.", default="on_completion",
           choices=("on_completion", "on_successful_completion"), blackboard=False),),
    """Run the child to completion once, then keep reporting that result without re-running it.

    - on_completion: the first SUCCESS or FAILURE is final.
    - on_successful_completion: only SUCCESS is final; failures are re-run.
    """,
)

ETERNAL_GUARD = _with(
    "eternal_guard",
    _eternal_guard,
    (Param("condition", "node", "A condition subtree checked before every tick of the child."),),
    """Tick the child only while a condition holds, re-checking it on every tick.

    - FAILURE as soon as the condition fails; a running child is stopped (preempted).
    - Otherwise the child's status.

    .. code-block:: yaml

        - eternal_guard:
            condition: {check_blackboard: {key: grasp_ok, op: "==", value: true}}
            child: push
    """,
)

INVERTER = _simple("inverter", py_trees.decorators.Inverter,
                   "Swap SUCCESS and FAILURE; RUNNING passes through.")
FAILURE_IS_SUCCESS = _simple("failure_is_success", py_trees.decorators.FailureIsSuccess,
                             "Report a child FAILURE as SUCCESS.")
SUCCESS_IS_FAILURE = _simple("success_is_failure", py_trees.decorators.SuccessIsFailure,
                             "Report a child SUCCESS as FAILURE.")
RUNNING_IS_FAILURE = _simple("running_is_failure", py_trees.decorators.RunningIsFailure,
                             "Report a child RUNNING as FAILURE.")
RUNNING_IS_SUCCESS = _simple("running_is_success", py_trees.decorators.RunningIsSuccess,
                             "Report a child RUNNING as SUCCESS.")
FAILURE_IS_RUNNING = _simple("failure_is_running", py_trees.decorators.FailureIsRunning,
                             "Report a child FAILURE as RUNNING.")
SUCCESS_IS_RUNNING = _simple("success_is_running", py_trees.decorators.SuccessIsRunning,
                             "Report a child SUCCESS as RUNNING.")

#: The node types of this module, ``(name, node type)`` pairs.
NODE_TYPES = tuple((t.name, t) for t in (
    RETRY, REPEAT, TIMEOUT, ONE_SHOT, ETERNAL_GUARD, INVERTER, FAILURE_IS_SUCCESS,
    SUCCESS_IS_FAILURE, RUNNING_IS_FAILURE, RUNNING_IS_SUCCESS, FAILURE_IS_RUNNING,
    SUCCESS_IS_RUNNING,
))
