# expect: fault 'load_cell_stuck': give 'at_s' or 'when', not both
# at: 7:7
version: 1
blackboard: {grasp_settled: false}
faults:
  - load_cell_stuck:
      at_s: 1.0
      when: grasp_settled
root: success
