"""Physical disturbances: a tug on the held block, a heavier object to push.

These are the disturbances the slip guard is designed for: both make the gentle grip slip at a
moment the tree did not choose, and the recovery (release, back off, regrip firm) must still
finish the task.
"""

from __future__ import annotations

import numpy as np

from ..vocabulary.params import Param
from .base import SCHEDULE_PARAMS, Fault


class Tug(Fault):
    """A sudden external pull of ``force_n`` on the held block, for ``duration_s`` (default
    0.3 s), along ``direction`` (world frame; default: against the push, blackboard
    ``push_direction``, else straight down). Nothing happens when no block is held.

    With ``while_held`` (the default) the pull on a held block ends early when the block
    leaves the fingers: it is a disturbance of the grasp (a snag, a hand), not a force on a
    free block. A 6 N pull that went on for 0.1 s after the recovery's release threw the
    mated pair 56 cm across the table (fault campaign, tug seed 1014), which no recovery
    can follow."""

    PARAMS = (
        *SCHEDULE_PARAMS[:3],
        Param("duration_s", "float", "How long the pull lasts (s).", default=0.3, minimum=0.0,
              maximum=1e6, blackboard=False),
        Param("force_n", "float", "The pull's magnitude (N).", default=6.0, minimum=0.0,
              maximum=200.0, blackboard=False),
        Param("direction", "list", "Pull direction [x, y, z] (world frame); null: against "
              "the push.", default=None, items="float", blackboard=False),
        Param("block", "str", "The block pulled; null: the one held between the pads.",
              default=None, blackboard=False),
        Param("while_held", "bool", "End the pull when the block leaves the fingers.",
              default=True, blackboard=False),
    )

    @staticmethod
    def check(params):
        problems = Fault.check(params)
        direction = params.get("direction")
        if direction is not None and (len(direction) != 3 or not any(direction)):
            problems.append("'direction' needs 3 components, not all zero")
        return problems

    def start(self, world, blackboard) -> str:
        self._body = self.params["block"] or next(iter(sorted(world.blocks_gripped())), None)
        if self._body is None:
            return "no block held: nothing to tug"
        self._held = self._body in world.blocks_gripped()
        direction = self.params["direction"]
        if direction is None:
            push = blackboard.get("push_direction")
            direction = [-float(push[0]), -float(push[1]), 0.0] if push else [0.0, 0.0, -1.0]
        unit = np.asarray(direction, dtype=float)
        unit /= np.linalg.norm(unit)
        world.apply_external_force(self._body, self.params["force_n"] * unit)
        shown = ", ".join(f"{v:.2f}" for v in unit)
        return f"tugging {self._body} with {self.params['force_n']:g} N along [{shown}]"

    def finished(self, world) -> bool:
        return bool(self.params["while_held"]) and getattr(self, "_held", False) \
            and self._body not in world.blocks_gripped()

    def stop(self, world) -> None:
        if self._body is not None:
            world.apply_external_force(self._body, np.zeros(3))


class HeavyMass(Fault):
    """The heavy object's mass is multiplied by ``factor`` (someone puts a ream on top)."""

    PARAMS = (
        *SCHEDULE_PARAMS,
        Param("factor", "float", "Mass multiplier.", default=1.3, minimum=0.01,
              maximum=100.0, blackboard=False),
    )

    def start(self, world, blackboard) -> str:
        self._before = world.heavy_mass_kg
        world.set_heavy_mass_kg(self._before * self.params["factor"])
        return f"heavy object {self._before:.2f} -> {world.heavy_mass_kg:.2f} kg"

    def stop(self, world) -> None:
        world.set_heavy_mass_kg(self._before)


FAULT_TYPES = (("tug", Tug), ("heavy_mass", HeavyMass))
