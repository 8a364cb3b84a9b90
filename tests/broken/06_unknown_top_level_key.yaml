# expect: unknown top-level key 'subtree' (did you mean 'subtrees'?)
# at: 4:1
version: 1
subtree:
  x: success
root: success
