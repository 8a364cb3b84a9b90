# expect: unknown top-level key 'subtree' (did you mean 'subtrees'?)
version: 1
subtree:
  x: success
root: success
