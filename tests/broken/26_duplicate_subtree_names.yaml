# expect: duplicate subtree name 'recover' (first defined at line 5)
# at: 6:3
version: 1
subtrees:
  recover: success
  recover: failure
root:
  subtree: recover
