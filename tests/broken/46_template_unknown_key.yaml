# expect: unknown blackboard key 'gripp' (did you mean 'grip'?)
# at: 6:18
version: 1
blackboard: {grip: gentle}
root:
  log: {message: "holding with a {gripp} grip"}
