# expect: invalid value 'maybe'
# at: 6:50
version: 1
blackboard: {flag: true}
root:
  check_blackboard: {key: flag, op: "==", value: !!bool maybe}
