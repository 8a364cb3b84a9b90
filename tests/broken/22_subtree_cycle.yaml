# expect: subtree cycle: a -> b -> a
version: 1
subtrees:
  a:
    sequence: {memory: true, children: [success, subtree: b]}
  b:
    selector: {memory: true, children: [{subtree: a}]}
root:
  subtree: a
