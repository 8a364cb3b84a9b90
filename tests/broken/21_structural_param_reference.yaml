# expect: parameter 'memory' of 'sequence' cannot be a blackboard reference
# at: 7:13
version: 1
blackboard: {m: true}
root:
  sequence:
    memory: "{m}"
    children: [success]
