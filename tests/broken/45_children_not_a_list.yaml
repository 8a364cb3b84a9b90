# expect: 'children' of 'sequence' expects a list of nodes, got str
# at: 5:38
version: 1
root:
  sequence: {memory: true, children: success}
