# expect: placeholder '{grip_n:.1q}' has a format spec that formats nothing
# at: 6:18
version: 1
blackboard: {grip_n: 5.7}
root:
  log: {message: "grip {grip_n:.1q} N"}
