# trees/assembly.yaml with the rnn slip detector (its shipped weights) in the guard.
version: 1
name: assembly_rnn
description: The assembly task with the rnn slip detector.
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: yolo_obb
  slip_detector: {name: rnn, params: {weights: "shipped:task"}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 7}}
root:
  include: assembly.yaml
