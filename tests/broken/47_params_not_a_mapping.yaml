# expect: parameters of 'wait' must be a mapping, got int
# at: 5:9
version: 1
root:
  wait: 5
