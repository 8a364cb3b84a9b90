# The fault matrix of the README's fault campaign (bt_assembly.faults.matrix):
#
#   bt-assembly eval trees/assembly.yaml --faults trees/faults/matrix.yaml --episodes 30 \
#     --seed 1000 --out runs/faults
#
# Every scenario runs on the same seeds. Times: the guard becomes active (blackboard
# slip_guard_active) when the guarded push starts; the first capture happens about 3.3 s
# after the start; the gentle grip's own slip begins 1-10 s into the push.
version: 1
description: Each fault type of bt_assembly.faults once, on the paper's assembly task.
scenarios:
  none:
    description: no fault (the baseline on the same seeds)
    faults: []
  tug:
    description: a 6 N pull on the held block against the push for 0.3 s, 0.5 s into the guarded push
    designed_for: true
    faults:
      - tug: {when: slip_guard_active, after_s: 0.5, force_n: 6.0, duration_s: 0.3}
  heavy_mass:
    description: the heavy object becomes 30 % heavier as the guarded push starts
    designed_for: true
    faults:
      - heavy_mass: {when: slip_guard_active, factor: 1.3}
  load_cell_dropout:
    description: no load-cell samples for 1 s, 0.5 s into the guarded push
    faults:
      - load_cell_dropout: {when: slip_guard_active, after_s: 0.5, duration_s: 1.0}
  load_cell_stuck:
    description: the load cell freezes 0.5 s into the guarded push, for good
    faults:
      - load_cell_stuck: {when: slip_guard_active, after_s: 0.5}
  load_cell_nan:
    description: NaN readings for 0.2 s, 0.5 s into the guarded push
    faults:
      - load_cell_spikes: {when: slip_guard_active, after_s: 0.5, duration_s: 0.2, kind: nan}
  load_cell_out_of_range:
    description: 500 N readings for 0.2 s, 0.5 s into the guarded push
    faults:
      - load_cell_spikes: {when: slip_guard_active, after_s: 0.5, duration_s: 0.2,
                           kind: out_of_range, magnitude_n: 500.0}
  load_cell_drift:
    description: the reading drifts +1 N/s from the start of the guarded push, for good
    faults:
      - load_cell_drift: {when: slip_guard_active, rate_n_per_s: 1.0}
  load_cell_noise:
    description: 0.05 N of extra white noise (5 times the sensor's) throughout
    faults:
      - load_cell_noise: {at_s: 0.0, std_n: 0.05}
  camera_black:
    description: black frames for the first 3.5 s (the first capture)
    faults:
      - camera_black: {at_s: 0.0, duration_s: 3.5}
  camera_missing:
    description: no frames for the first 3.5 s (the first capture)
    faults:
      - camera_missing: {at_s: 0.0, duration_s: 3.5}
  depth_holes:
    description: 60 % of the depth pixels are holes throughout
    faults:
      - depth_holes: {at_s: 0.0, fraction: 0.6}
  slip_detector_raises:
    description: the slip detector raises on its 10th sample of the guarded push
    faults:
      - plugin_raises: {when: slip_guard_active, role: slip_detector, call: 10}
  vision_raises:
    description: the vision plugin raises on its first call
    faults:
      - plugin_raises: {at_s: 0.0, role: vision, call: 1}
