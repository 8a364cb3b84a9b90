# The built-in assembly task with the force_drop slip detector in its guard (the paper's vote:
# 7 of the last 10 windows flagged). Install the plugin first.
version: 1
name: assembly_force_drop
description: The assembly task guarded by the force_drop slip detector.
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: yolo_obb
  slip_detector: {name: force_drop, params: {drop: 0.15}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 7}}
root:
  include: builtin:assembly
