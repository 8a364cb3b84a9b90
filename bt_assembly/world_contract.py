"""The world contract: what a scene provides, what a node may use, what a fault may intercept.

A *scene* (the ``scenes`` plugin kind, ``scene: NAME`` in a tree file) is a factory whose
instances implement :class:`World`; the registry checks its methods when the scene registers
(:data:`WORLD_METHODS`). Everything beyond :class:`World` is a *capability*, a protocol that a
scene implements when it has that part and that the nodes using the part need:

- :class:`World`: the runner calls ``reset``, ``step``, ``close`` (faults act in ``step``);
- :class:`Clocked`: ``time_s``, the physics time (fault schedules, campaigns; not faulted);
- :class:`ArmWorld`: ``kinematics``, ``arm``, ``tcp_pose`` (motion nodes; not faulted);
- :class:`GripperWorld`: ``gripper``, ``data`` (gripper nodes; not faulted);
- :class:`LoadCellWorld`: ``load_cell_n``, ``load_cell_sample``, ``load_cell_history`` (the
  slip guard, grip and contact checks; **faults intercept** the stream);
- :class:`CameraWorld`: ``camera`` (``detect_blocks``, video; **faults intercept** the frames);
- :class:`SceneChecks`: ``block_pose``, ``blocks_between_pads``, ``blocks_gripped``,
  ``latched``, ``heavy_displacement_m`` (the task nodes' postconditions; not faulted);
- :class:`Telemetry`: ``telemetry`` (the run log's ``world`` entry; under faults it shows the
  reading the tree sees);
- :class:`GroundTruth`: ``params``, ``peak_grip_force_n``, ``block_in_tcp``,
  ``friction_utilization`` (campaigns and studies only, never nodes; never faulted);
- :class:`Disturbances`: ``heavy_mass_kg``, ``set_heavy_mass_kg``, ``apply_external_force``
  (what the physical faults act through, on the real world).

:class:`TaskWorld` is what the assembly task's nodes need together; :class:`AssemblyScene` is
everything the built-in ``assembly`` scene (:class:`bt_assembly.sim.world.AssemblyWorld`)
provides. The protocols are structural: a scene needs no base class.

**One clock.** Nodes read time from the runner's clock, ``context.clock.time_s`` (the simulated
time at the start of the current tick, ``tick * period_s``), never from the world: it is the
time every event of the run log is stamped with and that the ``timeout`` decorator counts, it
is exact (no accumulated floating-point sum), and it exists in trees without a scene. The
world's :attr:`Clocked.time_s` is the physics' own time: it stamps the load-cell samples, and
fault schedules and campaigns (which act on and judge the physics) read it. The runner keeps
the two equal at every tick: it resets the world (physics time 0) before the first tick, and
steps it by exactly one control period after each (a scene refuses a period it cannot step in
whole physics steps), so they differ only by the rounding of the physics' sum of time steps
(about 1e-12 s after an hour; node comparisons allow 1e-9 s). A scene whose ``reset`` does not
start its clock at 0 would break that; the check is a test (``tests/test_world_contract.py``).

**Faults.** When a tree file declares faults, nodes see the world through
:class:`bt_assembly.faults.injector.FaultyWorld`, which implements every protocol here by name:
the members marked "faults intercept" pass through the active faults, the others are the real
world's. Ground truth is never faulted, so a campaign judges the physics, not what the tree
perceived. A new member of a scene reaches nodes only once it is declared here and delegated
there (a test checks that every member declared here is).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class World(Protocol):
    """A simulated scene that a tree runs against, one control period per tick (every scene).

    Nodes never call these: the runner does, in this order: ``reset`` once, then after every
    tick of the tree ``step``, and ``close`` at the end of the run (also when the start fails).
    """

    def reset(self, seed: int) -> None:
        """Start a new episode, randomized from ``seed``; the physics time starts at 0."""

    def step(self, period_s: float) -> None:
        """Advance the simulation by one control period (faults start, end and act here)."""

    def close(self) -> None:
        """Release resources (renderers, files); called once, at the end of the run."""


@runtime_checkable
class Clocked(Protocol):
    """A scene with a physics clock."""

    @property
    def time_s(self) -> float:
        """The physics time (s) since ``reset``. Fault schedules (``at_s``) and campaigns read
        it; nodes read ``context.clock.time_s`` instead, which the runner keeps equal (see the
        module docstring). Not faulted."""


@runtime_checkable
class ArmWorld(Protocol):
    """A position-controlled arm with a tool centre point (TCP). Not faulted: commands go to
    the real controller."""

    @property
    def kinematics(self) -> Any:
        """The arm's kinematic model (:class:`bt_assembly.sim.kinematics.ArmKinematics`): nodes use
        ``forward(q)`` and ``solve_ik`` to plan and check reach, and hand it to the trajectories
        they start (:class:`~bt_assembly.sim.trajectory.CartesianMove`)."""

    @property
    def arm(self) -> Any:
        """The arm controller (:class:`bt_assembly.sim.servo.ArmController`): nodes ``start`` a
        move, read ``move``, ``busy`` and ``q_ref`` (the reference pose, where the next move
        starts) and ``preempt`` a move when they stop."""

    def tcp_pose(self) -> tuple[Any, Any]:
        """The measured TCP position (m, world frame) and rotation matrix: where the tool is,
        tracking error included (nodes check arrivals and read the tool's yaw)."""


@runtime_checkable
class GripperWorld(Protocol):
    """A parallel gripper. Not faulted."""

    @property
    def gripper(self) -> Any:
        """The gripper device (:class:`bt_assembly.sim.gripper_device.Gripper`): nodes command
        an opening (``command_opening_m``, ``command_closure``, ``open``) and read
        ``commanded_opening_m``, ``target_opening_m``, ``max_opening_m`` and
        ``opening_m(data)``."""

    @property
    def data(self) -> Any:
        """The simulator state the devices read (MuJoCo ``MjData``); nodes pass it to
        ``gripper.opening_m`` and nothing else."""


@runtime_checkable
class LoadCellWorld(Protocol):
    """The fingertip load cell behind the left pad, a 20 Hz stream of normal-force samples.

    Faults intercept all three: a faulted tree sees the stream as the active load-cell faults
    make it (a dropout is a time stamp that stops advancing, a stuck cell repeats a value).
    """

    def load_cell_n(self) -> float:
        """The latest reading (N), NaN before the first: grip and contact checks."""

    def load_cell_sample(self) -> tuple[float, float]:
        """The latest sample as (time stamp in s, reading in N): the slip guard, which must
        tell a new sample from a repeated one."""

    def load_cell_history(self, since_s: float) -> list[tuple[float, float]]:
        """The buffered samples time-stamped after ``since_s``, oldest first: a node that
        starts watching reads what the stream said just before it did."""


@runtime_checkable
class CameraWorld(Protocol):
    """RGB-D cameras. Faults intercept the frames (black, missing, depth holes)."""

    def camera(self, name: str, width: int, height: int) -> Any:
        """One :class:`bt_assembly.protocols.CameraFrame` from camera ``name``: perception
        nodes detect blocks in it; video recording films it. May raise (a missing frame)."""


@runtime_checkable
class SceneChecks(Protocol):
    """What the task nodes check their postconditions on (a real cell would use its own
    sensing for these: a latch switch, the gripper's width, a tracked object). Not faulted."""

    def block_pose(self, block: str) -> Any:
        """A block's :class:`bt_assembly.protocols.BlockPose` (is a picked block lifted?)."""

    def blocks_between_pads(self) -> set[str]:
        """The blocks touching both pads (is the block held, has the release let go?)."""

    def blocks_gripped(self) -> set[str]:
        """The blocks squeezed between the pads (the ``tug`` fault pulls the held one)."""

    def latched(self, first: str, second: str) -> bool:
        """Whether the two blocks' magnets hold them together (did the mate succeed?)."""

    def heavy_displacement_m(self) -> float:
        """How far the heavy object has moved since ``reset`` (m) (did the push move it?)."""


@runtime_checkable
class Telemetry(Protocol):
    """What the run log records of the world after every tick."""

    def telemetry(self) -> dict[str, Any]:
        """A small JSON-able dict (the assembly scene: ``time_s``, ``load_cell_n``, ``tcp_m``,
        ``gripper_opening_m``, ``heavy_displacement_m``). Under faults, ``load_cell_n`` is the
        reading the tree sees and ``faults`` lists the active ones."""


@runtime_checkable
class GroundTruth(Protocol):
    """The physics' truth, for campaigns and studies that judge a run; never for nodes, never
    faulted."""

    @property
    def params(self) -> dict[str, Any]:
        """The scene's validated parameters (a campaign reads ``max_grip_force_n``)."""

    @property
    def peak_grip_force_n(self) -> float:
        """The largest true pad normal force since ``reset`` (N)."""

    def block_in_tcp(self, block: str) -> Any:
        """A block's position in the TCP frame (m): slip is this moving while held."""

    def friction_utilization(self) -> float:
        """The load-cell pad's shear over its static friction limit (1: about to slide)."""


@runtime_checkable
class Disturbances(Protocol):
    """What physical faults act through (they get the real world, not the faulted view)."""

    @property
    def heavy_mass_kg(self) -> float:
        """The heavy object's mass (kg)."""

    def set_heavy_mass_kg(self, mass_kg: float) -> None:
        """Change the heavy object's mass (``heavy_mass`` fault)."""

    def apply_external_force(self, body: str, force_n: Any) -> None:
        """Apply a constant world-frame force (N) to a body until changed (``tug`` fault)."""


@runtime_checkable
class TaskWorld(World, Clocked, ArmWorld, GripperWorld, LoadCellWorld, CameraWorld, SceneChecks,
                Protocol):
    """What the assembly task's nodes need of their scene, together."""


@runtime_checkable
class AssemblyScene(TaskWorld, Telemetry, GroundTruth, Disturbances, Protocol):
    """Everything the built-in ``assembly`` scene provides, and a faulted view must too."""


def members(protocol: type) -> tuple[str, ...]:
    """The members ``protocol`` declares (its own and its bases'), in declaration order."""
    names: list[str] = []
    for cls in reversed(protocol.__mro__):
        if cls is object or cls is Protocol or not getattr(cls, "_is_protocol", False):
            continue
        for name in cls.__dict__:
            if not name.startswith("_") and name not in names:
                names.append(name)
    return tuple(names)


#: The methods every scene factory must provide, checked when a scene plugin registers.
WORLD_METHODS: tuple[str, ...] = members(World)
