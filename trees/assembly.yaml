# yaml-language-server: $schema=../bt-assembly.schema.json
#
# The paper's task (section IV), autonomously, in the simulated xArm-7 scene:
# detect the blocks (YOLOv8-OBB on the wrist camera), pick the black block with a gentle grip,
# mate it with the blue block (magnetic connectors), turn the assembly towards the heavy object
# and push it. The gentle grip cannot hold the push: the block slips in the fingers, the slip
# guard (LSTMs on the 20 Hz fingertip normal force, a vote over their flags) declares slip,
# and the recovery branch releases, backs off 8 cm against the push, regrips with the firm
# grip and finishes the push.
#
# The guard is the paper's LSTM (force input) beside the same network on the force gradient,
# both trained with rel-motion(5) tags on the push phase of recorded task episodes (and the
# 2 s before it), half of them tugged (bt-assembly slip generate task --tugs); their mean
# probability is flagged at 0.5 and slip is declared when more than 5 of the last 10 flags
# are set. They judge the grasps of this gripper (its envelope below); any other grasp (the
# tree on another gripper, or a slip set of another one) is judged by the detector trained
# across slip domains, which transfers where the task's pair does not (README, slip
# detection across domains). On seeds 0-99 (bt-assembly eval trees/assembly.yaml --episodes 100) it declared
# every slip, 98 of 98, and succeeded 100 times (README, the task's campaigns). The
# rig-trained Model 1 (`weights: shipped`, the plugin's default) does not transfer to the
# gripper's push (reports/slip/README.md says by how much).
#
# Variants (same file with one choice changed): trees/assembly_no_guard.yaml (gentle grip,
# no guard), trees/assembly_firm.yaml (firm grip throughout), trees/assembly_oracle.yaml (true
# poses instead of vision) and trees/assembly_<detector>.yaml for each slip detector.
version: 1
name: assembly
description: Detect, pick black gently, mate with blue, push; on slip release, back off, regrip firm, finish.
tick_period_s: 0.05
scene: {name: assembly, params: {randomize: true}}
plugins:
  vision: yolo_obb
  slip_detector:
    name: ensemble
    params:
      members:
        - {name: lstm, params: {weights: "shipped:task"}}
        - {name: lstm, params: {weights: "shipped:task_gradient"}}
      combine: mean
      # the grasps the task LSTMs were trained on (bt-assembly slip envelope task data/task):
      # a grasp whose first window reads another grip level or load-cell noise, or whose
      # readings are off the 5 mN grid of the cell they were trained on, is another
      # gripper's, and the CNN trained on every slip domain judges it (flagged at the
      # threshold calibrated in its weights file)
      envelope: {level_n: [3.582, 17.1875], noise_n: [0.0084, 0.2883], resolution_n: 0.005}
      elsewhere:
        - {name: cnn, params: {weights: "shipped:zoo"}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 6}}

subtrees:
  push_heavy:
    # the push and the guard tick side by side; the push's success ends the guard, the
    # guard's slip declaration (FAILURE) preempts the push
    parallel:
      name: guarded_push
      policy: success_on_one
      children:
        - push: {direction: [0, 1], distance_m: 0.11, speed_m_s: 0.03}
        # the guard's first window is filled with the last second of the settled grasp
        # before the push, so a slip early in the push is judged on a full window
        # its force-step and lost-grasp checks also need a change of 6 times the grasp's
        # reading noise (on a low grip, 22 % of the grip is what the noise does)
        - slip_guard: {history_s: 1.0, noise_multiple: 6.0}

  recover:
    sequence:
      name: corrective_action
      memory: true
      children:
        - log: {message: "slip declared: release, back off 8 cm, regrip firm", level: warning}
        - release: {}
        - back_off: {distance_m: 0.08}
        - regrip: {grip: firm}
        # the firm grip holds the push (bt-assembly eval trees/assembly_firm.yaml); the guard
        # stays out of it: its shear take-up at contact resembles a gentle grip's onset. The
        # push feels for the heavy object first, so it reaches it even when a long slip has
        # pulled the block back in the fingers: by stall (the arm's encoders trail its
        # command by 2 mm more: about 1 mm in free motion, 4 mm against the object), not by
        # the load cell, which a drifting or stuck reading would hide. A heavy object the firm
        # grip cannot move (the wide world draws up to 5 kg) lets the block slide through the
        # fingers instead, stick-slipping on the pads: the arm's lag then jerks from sample to
        # sample, and the push fails with that reason rather than ending as if pushed
        - push: {name: finish_push, direction: [0, 1], contact_lag_m: 0.002, distance_m: 0.11,
                 speed_m_s: 0.03, max_lag_jitter_m: 0.00023}

root:
  sequence:
    name: assembly
    memory: true
    children:
      # a failed detection (a block not found, no camera frame, a vision plugin error) is
      # retried from a second, higher observation pose, then once more from both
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
            - subtree: recover
