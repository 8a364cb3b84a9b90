# expect: parameter 'code' of 'script_condition': 'a = 1': syntax error
# at: 6:28
version: 1
blackboard: {a: 0}
root:
  script_condition: {code: "a = 1"}
