# expect: parameter 'ticks' of 'wait': blackboard key 'n' expects int, got str 'three'
# at: 6:17
version: 1
blackboard: {n: three}
root:
  wait: {ticks: "{n}"}
