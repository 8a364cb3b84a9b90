# expect: 'set_blackboard' reads and writes no fixed blackboard key: there is nothing to remap
# at: 5:38
version: 1
root:
  set_blackboard: {key: a, value: 1, remap: {a: b}}
