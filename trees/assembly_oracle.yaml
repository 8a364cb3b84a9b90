# trees/assembly.yaml with the true block poses instead of vision (a test and ablation
# baseline: what the task achieves when perception is perfect).
version: 1
name: assembly_oracle
description: The assembly task with oracle vision (true poses from the simulator).
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: oracle
  slip_detector: {name: lstm, params: {weights: "shipped:task"}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 7}}
root:
  include: assembly.yaml
