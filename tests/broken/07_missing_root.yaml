# expect: missing 'root'
version: 1
name: rootless
subtrees:
  orphan: success
