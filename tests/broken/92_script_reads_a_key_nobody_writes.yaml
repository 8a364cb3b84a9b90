# expect: unknown blackboard key 'atempts' (did you mean 'attempts'?)
# at: 6:18
version: 1
blackboard: {attempts: 0}
root:
  script: {code: "attempts = atempts + 1"}
