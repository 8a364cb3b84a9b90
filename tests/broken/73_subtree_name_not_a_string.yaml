# expect: 'name' expects a non-empty str, got int
# at: 6:32
version: 1
subtrees:
  r: success
root: {subtree: {ref: r, name: 5}}
