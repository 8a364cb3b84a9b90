# Baseline for trees/assembly.yaml. No slip guard: the gentle grip throughout (the baseline that shows why the guard matters).
version: 1
name: assembly_no_guard
description: "No slip guard, the gentle grip throughout (the baseline that shows why the guard matters)."
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: yolo_obb
root:
  sequence:
    name: assembly
    memory: true
    children:
      - retry:
          name: find_blocks
          num_failures: 2
          child:
            detect_blocks: {required: [black, blue]}
      - pick: {block: black, grip: gentle}
      - mate: {target: blue}
      - orient: {direction: [0, 1]}
      - push: {direction: [0, 1], distance_m: 0.11, speed_m_s: 0.03}
