"""What an episode's ``reset(seed)`` draws: the randomization profiles of the assembly world.

A profile names the ranges a seed draws from. Two ship:

- ``nominal`` (the default, every campaign the README quotes before ``wide``): the pad-block
  static friction and its kinetic share, the block-table and heavy-table friction and the
  heavy object's mass, each uniform in :data:`NOMINAL_RANGES`; everything else as the scene
  and the tree's scene parameters set it.
- ``wide``: the same five draws from :data:`WIDE_RANGES` (the heavy object 1-5 kg) and, from a
  stream of its own (:func:`draw_wide`), the rest of :class:`WideDraw`: each block's mass, the
  heavy object's place, the scene's lighting, the wrist camera's mounting error, the load
  cell's noise and zero offset, and a reading delayed by a control period.

Why two streams: the nominal draws take the seed's generator in the order they always did, so
a ``nominal`` episode is the same, bit for bit, as before profiles existed (the slip sets,
the weights trained on them and the committed campaigns stay valid); ``wide`` adds its draws
from ``numpy.random.default_rng([seed, WIDE_STREAM])`` without moving the nominal ones.

What ``wide`` leaves fixed, and why:

- block sizes: the magnets' connectors, the blocks' grasp and the planners' footprints
  (:mod:`bt_assembly.sim.task_geometry`) are one block size; a block of another size is a
  scene variant (``scene_mjcf``), not a draw;
- the table's height: the trees' heights are absolute (a grasp at 2 cm above the table top),
  so a table offset would be a test of a perception the trees do not have;
- where the heavy object may go: only away from the blocks (+y) and sideways, within the
  span the finishing push's contact search and the line-up tolerate; the planners know the
  scene's nominal heavy object, as the trees do.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: The profiles a scene's ``randomization`` parameter takes.
PROFILES = ("nominal", "wide")

#: Ranges (uniform) of the nominal profile; their midpoints are the values of ``randomize:
#: false``.
NOMINAL_RANGES: dict[str, tuple[float, float]] = {
    "pad_mu_static": (0.55, 0.75),
    "kinetic_ratio": (0.75, 0.9),  # mu_kinetic / mu_static, typical of rubber on PLA
    "block_table_mu": (0.3, 0.5),
    "heavy_table_mu": (0.27, 0.33),
    "heavy_mass_kg": (2.6, 3.4),
}

#: Ranges of the wide profile's five nominal quantities: rubber pads worn to new, blocks on a
#: slick or a rough table, the heavy object from 1 to 5 kg on a floor of 0.22-0.38.
WIDE_RANGES: dict[str, tuple[float, float]] = {
    "pad_mu_static": (0.5, 0.8),
    "kinetic_ratio": (0.7, 0.9),
    "block_table_mu": (0.25, 0.6),
    "heavy_table_mu": (0.22, 0.38),
    "heavy_mass_kg": (1.0, 5.0),
}

#: The second generator's stream key: ``default_rng([seed, WIDE_STREAM])``.
WIDE_STREAM = 7
#: Each block's mass as a share of the scene's (a printed block's infill): within what the
#: magnets (15 N a latch) and the gentle grip hold in every carry.
BLOCK_MASS_SCALE = (0.8, 1.25)
#: The heavy object's displacement from the scene's place, in m: sideways (x) and away from
#: the block area (+y) only.
HEAVY_OFFSET_X_M = (-0.02, 0.02)
HEAVY_OFFSET_Y_M = (0.0, 0.02)
#: The scene lights' diffuse and specular intensity as a share of the scene's.
LIGHT_SCALE = (0.6, 1.3)
#: The wrist camera's mounting error: a translation of at most this much per axis (m) and a
#: rotation about a random axis of at most this angle (rad). The vision is not told: it reads
#: the camera's pose from the arm's kinematics and the nominal mount, as a calibrated robot
#: whose calibration is this far off would.
CAMERA_OFFSET_M = 0.003
CAMERA_TILT_RAD = math.radians(1.0)
#: The load cell's noise standard deviation (N, log-uniform) and zero offset (N, uniform).
LOAD_CELL_NOISE_N = (0.005, 0.03)
LOAD_CELL_OFFSET_N = (-0.2, 0.2)
#: The share of episodes whose readings reach the tree one 20 Hz sample late (a driver's
#: buffer of one control period).
LATE_READING_SHARE = 0.5


@dataclass(frozen=True)
class WideDraw:
    """The ``wide`` profile's draws beyond the nominal five (recorded in run logs).

    Attributes:
        block_mass_scale: each block's mass as a share of the scene's, by block name.
        heavy_offset_m: the heavy object's (x, y) displacement from the scene's place, m.
        light_scale: the lights' intensity as a share of the scene's.
        camera_offset_m: the wrist camera's mounting error, a translation (x, y, z) in its
            own frame, m.
        camera_rotation: the mounting error's rotation as a unit quaternion (w, x, y, z).
        load_cell_noise_n: the load cell's noise standard deviation, N.
        load_cell_offset_n: the load cell's zero offset, N.
        reading_delay_samples: how many 20 Hz samples late the readings reach the tree (0 or
            1).
    """

    block_mass_scale: dict[str, float]
    heavy_offset_m: tuple[float, float]
    light_scale: float
    camera_offset_m: tuple[float, float, float]
    camera_rotation: tuple[float, float, float, float]
    load_cell_noise_n: float
    load_cell_offset_n: float
    reading_delay_samples: int

    def as_dict(self) -> dict[str, Any]:
        """The draws as plain JSON values."""
        return {key: (list(value) if isinstance(value, tuple) else value)
                for key, value in asdict(self).items()}


def check_profile(name: Any) -> str:
    """``name`` if it is a known profile.

    Raises:
        ValueError: naming the profiles.
    """
    if name not in PROFILES:
        raise ValueError(f"unknown randomization {name!r}; known: {', '.join(PROFILES)}")
    return str(name)


def ranges(profile: str) -> dict[str, tuple[float, float]]:
    """The five nominal quantities' ranges of ``profile``."""
    return WIDE_RANGES if check_profile(profile) == "wide" else NOMINAL_RANGES


def draw_physics(rng: np.random.Generator | None, profile: str = "nominal"
                 ) -> dict[str, float]:
    """The five nominal quantities of ``profile``, drawn from ``rng`` in their fixed order
    (the pad's static friction, the kinetic share, the block-table and heavy-table friction,
    the heavy object's mass), or their ranges' midpoints when ``rng`` is None. The pad's
    kinetic friction comes out as ``pad_mu_kinetic`` (the static one times the share)."""
    bounds = ranges(profile)

    def unit(key: str) -> float:
        low, high = bounds[key]
        return float(rng.uniform(low, high)) if rng is not None else (low + high) / 2

    mu_s = unit("pad_mu_static")
    return {"pad_mu_static": mu_s, "pad_mu_kinetic": mu_s * unit("kinetic_ratio"),
            "block_table_mu": unit("block_table_mu"),
            "heavy_table_mu": unit("heavy_table_mu"), "heavy_mass_kg": unit("heavy_mass_kg")}


def draw_wide(seed: int, blocks: tuple[str, ...]) -> WideDraw:
    """The ``wide`` profile's draws for ``seed`` (their own generator, see the module
    docstring), in a fixed order: block masses in ``blocks`` order, the heavy object's
    offset, the light, the camera's error, the load cell's noise, offset and delay."""
    rng = np.random.default_rng([int(seed), WIDE_STREAM])
    masses = {block: float(rng.uniform(*BLOCK_MASS_SCALE)) for block in blocks}
    offset = (float(rng.uniform(*HEAVY_OFFSET_X_M)), float(rng.uniform(*HEAVY_OFFSET_Y_M)))
    light = float(rng.uniform(*LIGHT_SCALE))
    shift = tuple(float(v) for v in rng.uniform(-CAMERA_OFFSET_M, CAMERA_OFFSET_M, 3))
    axis = rng.standard_normal(3)
    axis /= max(float(np.linalg.norm(axis)), 1e-12)
    angle = float(rng.uniform(0.0, CAMERA_TILT_RAD))
    rotation = (math.cos(angle / 2), *(float(a) * math.sin(angle / 2) for a in axis))
    low, high = LOAD_CELL_NOISE_N
    noise = float(math.exp(rng.uniform(math.log(low), math.log(high))))
    zero = float(rng.uniform(*LOAD_CELL_OFFSET_N))
    delay = int(rng.random() < LATE_READING_SHARE)
    return WideDraw(block_mass_scale=masses, heavy_offset_m=offset, light_scale=light,
                    camera_offset_m=shift, camera_rotation=rotation,  # type: ignore[arg-type]
                    load_cell_noise_n=noise, load_cell_offset_n=zero,
                    reading_delay_samples=delay)
