# expect: mapping keys must be strings, got '1'
# at: 5:3
version: 1
blackboard:
  1: one
root: success
