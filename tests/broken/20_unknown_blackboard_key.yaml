# expect: unknown blackboard key 'grip_mn' (did you mean 'grip_mm'?)
# at: 6:43
version: 1
blackboard: {grip_mm: 5.0}
root:
  set_blackboard: {key: target_mm, value: "{grip_mn}"}
