# expect: subtree cycle: a -> b -> a
# at: 8:51
version: 1
subtrees:
  a:
    sequence: {memory: true, children: [success, subtree: b]}
  b:
    selector: {memory: true, children: [{subtree: a}]}
root:
  subtree: a
