# expect: parameter 'memory' of 'sequence' cannot be a blackboard reference
version: 1
blackboard: {m: true}
root:
  sequence:
    memory: "{m}"
    children: [success]
