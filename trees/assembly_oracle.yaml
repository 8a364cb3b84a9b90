# trees/assembly.yaml with the true block poses instead of vision (a test and ablation
# baseline: what the task achieves when perception is perfect).
version: 1
name: assembly_oracle
description: The assembly task with oracle vision (true poses from the simulator).
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: oracle
  slip_detector:
    name: ensemble
    params:
      members:
        - {name: lstm, params: {weights: "shipped:task"}}
        - {name: lstm, params: {weights: "shipped:task_gradient"}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 6}}
root:
  include: assembly.yaml
