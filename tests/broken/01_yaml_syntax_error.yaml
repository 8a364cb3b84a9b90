# expect: YAML syntax error
# at: 5:55
version: 1
root:
  sequence: {memory: true, children: [success, failure}
