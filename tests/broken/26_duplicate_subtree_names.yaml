# expect: duplicate key 'recover' (first defined at line 4)
version: 1
subtrees:
  recover: success
  recover: failure
root:
  subtree: recover
