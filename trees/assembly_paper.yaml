# yaml-language-server: $schema=../bt-assembly.schema.json
#
# The paper's configuration of the task (section IV): trees/assembly.yaml with the guard the
# paper ran on its robot, and nothing more. Slip is declared only by the paper's Model 1, the
# LSTM on the 20 Hz normal force trained on simulation data with rel-motion(10) tags (here
# the rig set: `weights: shipped`, the plugin's default), its flags through the paper's
# aggregator, 7 of the last 10 windows. Everything the shipped guard adds is off:
# - no second network and no mean of two (assembly.yaml: two task-trained LSTMs, 6 of 10);
# - no force-step check (step_fraction: 0) and no lost-grasp check (lost_fraction: 0): the
#   paper declares slip from the detector's flags only;
# - no history (history_s: 0, the default): the first window fills during the push, as the
#   paper's detector started with the motion, so nothing is flagged in its first second.
# The guard's sensor checks stay (a reading beyond max_force_n, a dropout, a stuck sensor):
# they declare no slip, they stop the guard on a load cell that cannot be trusted, which the
# paper's robot would have needed as well.
#
# The recovery is assembly.yaml's (release, back off 8 cm, regrip firm, finish the push).
# Its campaign beside the shipped guard's: bt-assembly eval trees/assembly_paper.yaml
# --episodes 100 --seed 0 (the paper, on its robot: 9 of 10 demonstrations succeeded).
version: 1
name: assembly_paper
description: The assembly task with the paper's guard only (rig LSTM Model 1, vote 7 of 10, no extra checks).
tick_period_s: 0.05
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: yolo_obb
  slip_detector: {name: lstm, params: {weights: shipped}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 7}}

subtrees:
  push_heavy:
    # the push and the guard tick side by side; the push's success ends the guard, the
    # guard's slip declaration (FAILURE) preempts the push
    parallel:
      name: guarded_push
      policy: success_on_one
      children:
        - push: {direction: [0, 1], distance_m: 0.11, speed_m_s: 0.03}
        - slip_guard: {step_fraction: 0.0, lost_fraction: 0.0, history_s: 0.0}

root:
  sequence:
    name: assembly
    memory: true
    children:
      - retry:
          name: find_blocks
          num_failures: 2
          child:
            selector:
              name: observe
              memory: true
              children:
                - detect_blocks: {name: detect_from_above, required: [black, blue]}
                - detect_blocks: {name: detect_from_higher, pose: [0.46, 0.0, 0.48],
                                  required: [black, blue]}
      - pick: {block: black, grip: gentle}
      - mate: {target: blue}
      - orient: {direction: [0, 1]}
      - selector:
          name: push_with_recovery
          memory: true
          children:
            - subtree: push_heavy
            - include: {file: assembly.yaml, subtree: recover}
