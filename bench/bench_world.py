"""Benchmarks of the simulated world (run with `make bench`).

- physics steps per second of the assembly scene through the world API (``step``: servo
  commands, magnets, friction switching, load cell) versus bare ``mujoco.mj_step`` of the same
  compiled model in the same run, with the arm holding the black block (the world's overhead
  as a ratio: the median over interleaved pairs of chunks, robust to a shared machine's slow
  spells);
- the real-time factor of the scripted assembly sequence without rendering.

Prints a table and writes ``bench/results/world.json``.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import mujoco

from bt_assembly.sim.scripted import Script, run_scripted_assembly
from bt_assembly.sim.task_geometry import HOLD_HEIGHT_M
from bt_assembly.sim.world import AssemblyWorld


def holding_world() -> AssemblyWorld:
    world = AssemblyWorld(randomize=False)
    world.reset(1)
    script = Script(world)
    block = world.block_pose("black")
    x, y, _ = block.position_m
    script.move((x, y, 0.12), block.yaw_rad)
    script.move((x, y, HOLD_HEIGHT_M), block.yaw_rad, 0.05)
    script.grip(0.0085)
    return world


def steps_per_second(world: AssemblyWorld, seconds: float = 4.0, rounds: int = 16
                     ) -> tuple[float, float, float]:
    """World steps per second, bare ``mj_step`` per second and their ratio (the overhead).

    The two are timed in ``rounds`` interleaved pairs of chunks (``seconds`` of simulated time
    in all, for each), so a slow spell of a shared machine hits both sides of a pair; the
    figures are the medians over the pairs.
    """
    period = 0.05
    steps_per_period = round(period / world.model.opt.timestep)
    periods = max(1, round(seconds / period / rounds))
    count = periods * steps_per_period
    model, data = world.model, world.data
    api, bare = [], []
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(periods):
            world.step(period)
        api.append(count / (time.perf_counter() - start))
        start = time.perf_counter()
        for _ in range(count):
            mujoco.mj_step(model, data)
        bare.append(count / (time.perf_counter() - start))
    ratio = statistics.median(b / a for a, b in zip(api, bare, strict=True))
    return statistics.median(api), statistics.median(bare), ratio


def main() -> int:
    world = holding_world()
    api, bare, ratio = steps_per_second(world)
    start = time.perf_counter()
    result = run_scripted_assembly(1)
    wall = time.perf_counter() - start
    results = {
        "physics_timestep_s": world.model.opt.timestep,
        "world_steps_per_s": api,
        "bare_mj_step_per_s": bare,
        "overhead_ratio": ratio,
        "scripted_simulated_s": result.simulated_s,
        "scripted_wall_s": wall,
        "scripted_real_time_factor": result.simulated_s / wall,
    }
    print(f"{'benchmark':44} {'value':>12}")
    print(f"{'world.step, holding a block (steps/s)':44} {api:12.0f}")
    print(f"{'bare mj_step, same model and state (steps/s)':44} {bare:12.0f}")
    print(f"{'world overhead (ratio, median of pairs)':44} {ratio:12.2f}")
    print(f"{'scripted assembly, real-time factor':44} {result.simulated_s / wall:12.1f}")
    out = Path(__file__).parent / "results" / "world.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
