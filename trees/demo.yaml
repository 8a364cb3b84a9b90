# yaml-language-server: $schema=../bt-assembly.schema.json
#
# A simulator-free rehearsal of the assembly task's logic (the paper's section IV).
# The motion steps are stand-ins (`wait`) until the simulated world exists; the slip guard is
# stood in for by a check that a gentle grip does not hold the push. What is real here is the
# tree: the guarded push, the recovery branch (release, back off 8 cm, regrip firmer, finish the
# push) and its blackboard traffic, exactly as the full task will use them.
version: 1
name: demo
description: Rehearse the assembly task's slip recovery without a simulator.
tick_period_s: 0.05
blackboard:
  grip: gentle
  back_off_m: 0.08

subtrees:
  guarded_push:
    sequence:
      memory: true
      children:
        - log: {message: "pushing the heavy object with a {grip} grip"}
        - wait: {name: push, seconds: 0.5}
        # stands in for the slip guard: only a firm grip holds the push
        - check_blackboard: {name: grip_holds, key: grip, op: "==", value: firm}

  recover:
    sequence:
      memory: true
      children:
        - log: {message: "slip declared: release, back off {back_off_m} m, regrip firmer",
                level: warning}
        - wait: {name: release, seconds: 0.25}
        - wait: {name: back_off, seconds: 0.4}
        - set_blackboard: {name: regrip_firm, key: grip, value: firm}
        - subtree: {ref: guarded_push, name: finish_push}

root:
  sequence:
    name: assembly
    memory: true
    children:
      - wait: {name: detect_blocks, ticks: 2}
      - wait: {name: pick_black, seconds: 0.3}
      - wait: {name: mate_with_blue, seconds: 0.3}
      - selector:
          name: push_with_recovery
          memory: true
          children:
            - subtree: guarded_push
            - subtree: recover
      - log: {message: "task complete with a {grip} grip"}
