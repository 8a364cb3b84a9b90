"""``bt-assembly scene list|render|record|calibrate-grip``: the registered scenes, a camera
image of one, a GIF of the scripted task, and the grip-force calibration table."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .args import (
    chosen_registry,
    non_negative_int,
    positive_float,
    positive_int,
    write_text,
    writing,
)


def cmd_scene_list(args: argparse.Namespace) -> int:
    registry = chosen_registry(args)
    for name in registry.names("scenes"):
        entry = registry.get("scenes", name)
        print(f"{name}  ({entry.plugin})  {entry.summary}")
        for param in entry.params or ():
            default = "required" if param.required else f"default {json.dumps(param.default)}"
            print(f"    {param.name}: {param.describe_type()}, {default} -- {param.description}")
    return 0


def _world(args: argparse.Namespace, name: str):
    entry = chosen_registry(args).get("scenes", name)
    return entry.factory()


def cmd_scene_render(args: argparse.Namespace) -> int:
    from PIL import Image

    world = _world(args, args.name)
    try:
        world.reset(args.seed)
        image = Image.fromarray(world.camera(args.camera, args.width, args.height).rgb)
        out = Path(args.out)
        with writing(out):
            out.parent.mkdir(parents=True, exist_ok=True)
            image.save(out)
    finally:
        world.close()
    print(f"wrote {out} ({args.width}x{args.height}, camera {args.camera}, seed {args.seed})")
    return 0


def cmd_scene_record(args: argparse.Namespace) -> int:
    from ..sim.scripted import run_scripted_assembly
    from ..sim.world import AssemblyWorld
    from ..video import GifRecorder

    recorder = GifRecorder(args.camera, args.every, args.width, args.height)
    world = AssemblyWorld(randomize=False)
    try:
        result = run_scripted_assembly(args.seed, world=world, on_period=recorder.capture)
    finally:
        world.close()
    with writing(args.out):
        out = recorder.save(args.out, args.speed)
    print(f"wrote {out}: {len(recorder.frames)} frames of the scripted task, {args.speed:g}x "
          f"real time; gentle push slipped {result.gentle_slip_m * 1000:.0f} mm, firm push "
          f"moved the heavy object {result.firm_heavy_m * 1000:.0f} mm")
    return 0


def cmd_scene_calibrate_grip(args: argparse.Namespace) -> int:
    from ..sim.calibration import calibrate_grip

    table = calibrate_grip(args.seed)
    print(f"{'command opening (mm)':>21} {'closure past contact (mm)':>26} {'grip force (N)':>15}")
    for row in table:
        print(f"{row.command_opening_mm:21.1f} {row.closure_mm:26.1f} "
              f"{row.force_n:9.2f} ± {row.force_std_n:.2f}")
    if args.json:
        write_text(args.json, json.dumps([r.to_dict() for r in table], indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def add_parsers(sub) -> None:
    """Add ``scene`` and its actions to ``sub``, the main command's subparsers."""
    p = sub.add_parser("scene", help="list, render and calibrate the simulated scenes")
    scene = p.add_subparsers(dest="scene_command", required=True, metavar="ACTION")
    q = scene.add_parser("list", help="the registered scenes and their parameters")
    q.set_defaults(func=cmd_scene_list)
    q = scene.add_parser("render", help="render a camera of a freshly reset scene to PNG")
    q.add_argument("name", metavar="NAME", help="a scene name (see 'scene list')")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--camera", default="overview", help="overview, wrist, or a camera name")
    q.add_argument("--width", type=positive_int, default=640)
    q.add_argument("--height", type=positive_int, default=480)
    q.add_argument("--out", required=True, metavar="FILE.png")
    q.set_defaults(func=cmd_scene_render)
    q = scene.add_parser("record", help="record the scripted assembly task to an animated GIF")
    q.add_argument("--seed", type=non_negative_int, default=1, metavar="N")
    q.add_argument("--camera", default="overview", help="overview, wrist, or a camera name")
    q.add_argument("--every", type=positive_int, default=4, metavar="K",
                   help="one frame every K control periods (default 4: 5 frames/s simulated)")
    q.add_argument("--speed", type=positive_float, default=4.0,
                   help="playback speed-up (default 4)")
    q.add_argument("--width", type=positive_int, default=320)
    q.add_argument("--height", type=positive_int, default=240)
    q.add_argument("--out", required=True, metavar="FILE.gif")
    q.set_defaults(func=cmd_scene_record)
    q = scene.add_parser("calibrate-grip",
                         help="measure grip force against the gripper's position command")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    q.set_defaults(func=cmd_scene_calibrate_grip)

