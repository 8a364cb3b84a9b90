# expect: subtree expects a name or {ref: NAME}
# at: 7:12
version: 1
subtrees:
  recover: success
root:
  subtree: {ref: 5}
