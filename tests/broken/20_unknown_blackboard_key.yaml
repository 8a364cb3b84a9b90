# expect: unknown blackboard key 'grip_mn' (did you mean 'grip_mm'?)
version: 1
blackboard: {grip_mm: 5.0}
root:
  set_blackboard: {key: target_mm, value: "{grip_mn}"}
