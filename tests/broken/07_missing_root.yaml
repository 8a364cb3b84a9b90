# expect: missing 'root'
# at: 3:1
version: 1
name: rootless
subtrees:
  orphan: success
