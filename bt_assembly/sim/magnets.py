"""Magnetic connectors at the ends of the assembly blocks.

Each connector is a site on a block's end face whose x axis points out of the face. Two
connectors *latch* when

- their origins are within ``capture_distance_m`` of each other,
- their faces point at each other within ``capture_angle_deg`` (angle between one x axis and
  the reversed other), and
- each lies in front of the other's face (by more than ``-behind_tolerance_m``), so blocks never
  latch through each other or from the wrong side.

A latch activates the weld equality predefined between the two blocks (``magnet_<a>_<b>``),
posed so the two faces meet flush: the weld pulls the last millimetres closed, as magnets do.
The latch holds with a finite strength: it breaks when the weld's tensile force along the
connector axis exceeds ``strength_n`` or its shear force exceeds ``shear_strength_n``;
compression never breaks it (the faces carry it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np


@dataclass(frozen=True)
class MagnetConfig:
    """Latch geometry and strength (defaults are those of a pair of small neodymium discs).

    Attributes:
        capture_distance_m: largest distance between connector origins that latches.
        capture_angle_deg: largest misalignment of the faces that latches.
        behind_tolerance_m: how far one connector may sit behind the other's face.
        strength_n: tensile pull-off force.
        shear_strength_n: sideways force that breaks the latch.
    """

    capture_distance_m: float = 0.012
    capture_angle_deg: float = 12.0
    behind_tolerance_m: float = 0.002
    strength_n: float = 15.0
    shear_strength_n: float = 10.0

    def __post_init__(self) -> None:
        for name in ("capture_distance_m", "capture_angle_deg", "strength_n", "shear_strength_n"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"magnet {name} must be a positive number, got {value!r}")
        if not 0 < self.capture_angle_deg < 90:
            raise ValueError("magnet capture_angle_deg must be between 0 and 90 degrees")


@dataclass(frozen=True)
class Connector:
    """A connector site and the block body it belongs to."""

    name: str
    site_id: int
    body_id: int


@dataclass
class Latch:
    """An active latch between two connectors."""

    first: Connector
    second: Connector
    weld_id: int
    since_s: float


@dataclass(frozen=True)
class MagnetEvent:
    """A latch made or broken, for the run log."""

    time_s: float
    kind: str  # "latched" or "released"
    first: str
    second: str
    reason: str = ""


#: The constraint type of an equality's rows in ``data.efc_type``.
_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
_FLIP = np.diag([-1.0, -1.0, 1.0])  # 180 degrees about z: x and y reversed, z kept


def _pose(data: mujoco.MjData, body_id: int) -> tuple[np.ndarray, np.ndarray]:
    return data.xpos[body_id].copy(), data.xmat[body_id].reshape(3, 3).copy()


def _quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.reshape(9))
    return quat


@dataclass
class MagnetSystem:
    """All connectors of a scene and their latches; call :meth:`update` every physics step.

    Args:
        model: the compiled scene.
        connectors: site names of the connectors (each on a block body).
        config: latch geometry and strength.
    """

    model: mujoco.MjModel
    connectors: list[str]
    config: MagnetConfig = field(default_factory=MagnetConfig)

    def __post_init__(self) -> None:
        self._connectors: list[Connector] = []
        for name in self.connectors:
            site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
            if site < 0:
                raise ValueError(f"magnet connector site '{name}' is not in the scene")
            self._connectors.append(Connector(name, site, int(self.model.site_bodyid[site])))
        self._welds: dict[tuple[int, int], int] = {}
        for i in range(self.model.neq):
            if self.model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                pair = (int(self.model.eq_obj1id[i]), int(self.model.eq_obj2id[i]))
                self._welds[pair] = i
        self._capture_sq = self.config.capture_distance_m ** 2
        # per block: its connectors' largest distance from the block's origin (m)
        self._connector_offsets = {c.body_id: 0.0 for c in self._connectors}
        for c in self._connectors:
            self._connector_offsets[c.body_id] = max(
                self._connector_offsets[c.body_id],
                float(np.linalg.norm(self.model.site_pos[c.site_id])))
        self._cos_capture = math.cos(math.radians(self.config.capture_angle_deg))
        self.latches: list[Latch] = []
        self._calls = 0
        # pairs just pulled apart may not re-latch until they leave the capture distance
        self._separating: set[tuple[str, str]] = set()
        self._screen_pairs()

    def reset(self, data: mujoco.MjData) -> None:
        """Release every latch (a new episode)."""
        for weld in self._welds.values():
            data.eq_active[weld] = 0
        self.latches.clear()
        self._separating.clear()
        self._screen_pairs()

    def _screen_pairs(self) -> None:
        """The connector pairs that could latch now, grouped by block pair: both free, of two
        blocks not latched together (a latched pair sits flush, so it would pass the screen of
        :meth:`update` on every call after latching).

        Each group is ``(first body, second body, reach squared, site pairs)``: two connectors
        of the blocks can be within the capture distance only if the blocks' origins are
        within ``reach`` (the two connectors' largest distances from their block's origin, the
        capture distance and a micrometre for rounding), by the triangle inequality.
        """
        busy = {c.name for latch in self.latches for c in (latch.first, latch.second)}
        free = [c for c in self._connectors if c.name not in busy]
        groups: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for i, a in enumerate(free):
            for b in free[i + 1:]:
                if a.body_id != b.body_id and not self.latched(a.body_id, b.body_id):
                    key = (min(a.body_id, b.body_id), max(a.body_id, b.body_id))
                    groups.setdefault(key, []).append((a.site_id, b.site_id))
        offset, capture = self._connector_offsets, self.config.capture_distance_m
        self._screen = [(first, second,
                         (offset[first] + offset[second] + capture + 1e-6) ** 2, sites)
                        for (first, second), sites in groups.items()]

    def latched(self, first_body: int, second_body: int) -> bool:
        """Whether the two blocks are latched together."""
        return any({latch.first.body_id, latch.second.body_id} == {first_body, second_body}
                   for latch in self.latches)

    def update(self, data: mujoco.MjData) -> list[MagnetEvent]:
        """Make and break latches for the current state; returns what changed."""
        self._calls += 1
        # the weld force is read every fifth call: a latch is overloaded for a while, not once
        check_strength = self.latches and self._calls % 5 == 0
        events = self._break_overloaded(data) if check_strength else []
        # a screen first: on most checks no connector that could latch is near another
        if not self._separating and not self._any_pair_near(data):
            return events
        busy = {c.name for latch in self.latches for c in (latch.first, latch.second)}
        free = [c for c in self._connectors if c.name not in busy]
        for i, first in enumerate(free):
            for second in free[i + 1:]:
                if first.body_id == second.body_id or self.latched(first.body_id,
                                                                   second.body_id):
                    continue
                if (first.name, second.name) in self._separating:
                    if not self._near(data, first, second):
                        self._separating.discard((first.name, second.name))
                    continue
                if self._captures(data, first, second):
                    event = self._latch(data, first, second)
                    if event is not None:
                        events.append(event)
                        busy |= {first.name, second.name}
        return events

    # -- latching ----------------------------------------------------------------------

    def _any_pair_near(self, data: mujoco.MjData) -> bool:
        """Whether two connectors that could latch are within the capture distance: blocks
        whose origins are out of reach of each other are passed over first (plain floats: this
        runs every 4 ms, and per-call numpy overhead would cost more than the arithmetic)."""
        if not self._screen:
            return False
        xpos, site_xpos, limit = data.xpos.tolist(), None, self._capture_sq
        for first, second, reach_sq, sites in self._screen:
            ax, ay, az = xpos[first]
            bx, by, bz = xpos[second]
            dx, dy, dz = ax - bx, ay - by, az - bz
            if dx * dx + dy * dy + dz * dz > reach_sq:
                continue
            if site_xpos is None:
                site_xpos = data.site_xpos.tolist()
            for site_a, site_b in sites:
                ax, ay, az = site_xpos[site_a]
                bx, by, bz = site_xpos[site_b]
                dx, dy, dz = ax - bx, ay - by, az - bz
                if dx * dx + dy * dy + dz * dz <= limit:
                    return True
        return False

    def _near(self, data: mujoco.MjData, first: Connector, second: Connector) -> bool:
        offset = data.site_xpos[second.site_id] - data.site_xpos[first.site_id]
        return bool(offset @ offset <= self.config.capture_distance_m ** 2)

    def _captures(self, data: mujoco.MjData, first: Connector, second: Connector) -> bool:
        if not self._near(data, first, second):
            return False
        p1, p2 = data.site_xpos[first.site_id], data.site_xpos[second.site_id]
        offset = p2 - p1
        x1 = data.site_xmat[first.site_id].reshape(3, 3)[:, 0]
        x2 = data.site_xmat[second.site_id].reshape(3, 3)[:, 0]
        if -(x1 @ x2) < self._cos_capture:
            return False
        tolerance = self.config.behind_tolerance_m
        return offset @ x1 > -tolerance and -(offset @ x2) > -tolerance

    def _latch(self, data: mujoco.MjData, first: Connector, second: Connector):
        weld = self._welds.get((first.body_id, second.body_id))
        if weld is None:
            weld = self._welds.get((second.body_id, first.body_id))
            if weld is None:
                return None  # the scene defines no magnet weld for these two blocks
            first, second = second, first
        # relpose = pose of body2 in body1's frame, with the connector faces flush:
        # T_body2 = T_body1 * T_site1 * FLIP * inv(T_site2)
        s1_pos = self.model.site_pos[first.site_id]
        s1_rot = np.zeros(9)
        mujoco.mju_quat2Mat(s1_rot, self.model.site_quat[first.site_id])
        s2_pos = self.model.site_pos[second.site_id]
        s2_rot = np.zeros(9)
        mujoco.mju_quat2Mat(s2_rot, self.model.site_quat[second.site_id])
        r1, r2 = s1_rot.reshape(3, 3), s2_rot.reshape(3, 3)
        rotation = r1 @ _FLIP @ r2.T
        position = s1_pos - rotation @ s2_pos
        self.model.eq_data[weld, 0:3] = 0.0
        self.model.eq_data[weld, 3:6] = position
        self.model.eq_data[weld, 6:10] = _quat(rotation)
        self.model.eq_data[weld, 10] = 1.0
        data.eq_active[weld] = 1
        self.latches.append(Latch(first, second, weld, float(data.time)))
        self._screen_pairs()
        return MagnetEvent(float(data.time), "latched", first.name, second.name)

    def _break_overloaded(self, data: mujoco.MjData) -> list[MagnetEvent]:
        events = []
        for latch in list(self.latches):
            # an int, not the enum: numpy compares an array with a pybind11 enum element by
            # element in Python (0.4 ms on 300 rows)
            rows = np.flatnonzero((data.efc_type == _EQUALITY) & (data.efc_id == latch.weld_id))
            if rows.size < 3:
                continue
            force = data.efc_force[rows[:3]]
            axis = data.site_xmat[latch.first.site_id].reshape(3, 3)[:, 0]
            tension = float(force @ axis)  # > 0 pulls the faces apart (measured convention)
            shear = float(np.linalg.norm(force - (force @ axis) * axis))
            reason = ""
            if tension > self.config.strength_n:
                reason = f"pulled apart with {tension:.1f} N"
            elif shear > self.config.shear_strength_n:
                reason = f"sheared with {shear:.1f} N"
            if reason:
                data.eq_active[latch.weld_id] = 0
                self.latches.remove(latch)
                self._screen_pairs()
                names = sorted((latch.first.name, latch.second.name),
                               key=[c.name for c in self._connectors].index)
                self._separating.add((names[0], names[1]))
                events.append(MagnetEvent(float(data.time), "released", latch.first.name,
                                          latch.second.name, reason))
        return events
