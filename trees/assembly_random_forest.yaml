# trees/assembly.yaml with the random_forest slip detector (its shipped weights) in the guard.
version: 1
name: assembly_random_forest
description: The assembly task with the random_forest slip detector.
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: yolo_obb
  slip_detector: {name: random_forest, params: {weights: "shipped:task"}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 7}}
root:
  include: assembly.yaml
