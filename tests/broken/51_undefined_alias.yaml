# expect: YAML syntax error: found undefined alias 'recover'
# at: 5:39
version: 1
root:
  sequence: {memory: true, children: [*recover]}
