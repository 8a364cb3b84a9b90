"""Benchmarks of the simulated world (run with `make bench`).

- physics steps per second of the assembly scene through the world API (``step``: servo
  commands, magnets, friction switching, load cell) versus bare ``mujoco.mj_step`` of the same
  compiled model in the same run, with the arm holding the black block (the world's overhead
  as a ratio: the median over interleaved pairs of chunks, robust to a shared machine's slow
  spells);
- the real-time factor of the scripted assembly sequence without rendering, and where its
  ``world.step`` time goes, part by part (:func:`step_shares`).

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


def step_shares(seed: int = 1) -> dict[str, float]:
    """Where ``world.step`` spends its time in a scripted assembly (seconds per part).

    Each part of the step is wrapped with a timer at its class (``mj_step`` itself, the
    servos' period plans, the pads' slip speeds and friction switches, the magnets, the pad's
    shear and the load cell); ``loop and the rest`` is ``world.step``'s time less theirs.
    The wrappers add about 0.3 us a call, which this counts in the parts.
    """
    from bt_assembly.sim.friction import BodySlipSpeeds, StaticKineticFriction
    from bt_assembly.sim.gripper_device import Gripper
    from bt_assembly.sim.load_cell import LoadCell
    from bt_assembly.sim.magnets import MagnetSystem
    from bt_assembly.sim.servo import ArmController

    spent: dict[str, float] = {}
    clock = time.perf_counter

    def timed(key, function):
        spent[key] = 0.0

        def wrapper(*args, **kwargs):
            started = clock()
            try:
                return function(*args, **kwargs)
            finally:
                spent[key] += clock() - started
        return wrapper

    parts = [(mujoco, "mj_step", "mj_step"), (ArmController, "commands", "servo plans"),
             (Gripper, "commands", "servo plans (gripper)"),
             (BodySlipSpeeds, "__call__", "pad slip speeds"),
             (StaticKineticFriction, "advance", "friction switches"),
             (MagnetSystem, "update", "magnets"),
             (AssemblyWorld, "_left_pad_shear_n", "pad shear"),
             (LoadCell, "sample", "load cell"), (AssemblyWorld, "step", "world.step")]
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in parts]
    try:
        for owner, name, key in parts:
            setattr(owner, name, timed(key, getattr(owner, name)))
        run_scripted_assembly(seed)
    finally:
        for owner, name, function in originals:
            setattr(owner, name, function)
    total = spent.pop("world.step")
    spent["loop and the rest"] = total - sum(spent.values())
    return {"world_step_s": round(total, 3),
            "seconds": {k: round(v, 3) for k, v in spent.items()},
            "shares": {k: round(v / total, 3) for k, v in spent.items()}}


def main() -> int:
    world = holding_world()
    api, bare, ratio = steps_per_second(world)
    shares = step_shares()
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
        "scripted_step_shares": shares,
    }
    print(f"{'benchmark':44} {'value':>12}")
    print(f"{'world.step, holding a block (steps/s)':44} {api:12.0f}")
    print(f"{'bare mj_step, same model and state (steps/s)':44} {bare:12.0f}")
    print(f"{'world overhead (ratio, median of pairs)':44} {ratio:12.2f}")
    print(f"{'scripted assembly, real-time factor':44} {result.simulated_s / wall:12.1f}")
    print(f"where world.step's {shares['world_step_s']:.2f} s go in the scripted assembly:")
    for part, seconds in shares["seconds"].items():
        print(f"  {part:42} {seconds:8.3f} s {100 * shares['shares'][part]:5.1f} %")
    out = Path(__file__).parent / "results" / "world.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
