# expect: invalid blackboard key 'grip mm'
# at: 5:3
version: 1
blackboard:
  grip mm: 5.0
root: success
