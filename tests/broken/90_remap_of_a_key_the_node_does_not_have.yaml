# expect: 'slip_guard' reads or writes no key 'slip_declard' (did you mean 'slip_declared'?)
# at: 6:24
version: 1
blackboard: {grasp_settled: true}
root:
  slip_guard: {remap: {slip_declard: black_slip}}
