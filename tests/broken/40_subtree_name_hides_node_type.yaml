# expect: subtree name 'wait' hides a node type; choose another
# at: 5:3
version: 1
subtrees:
  wait: {wait: {ticks: 1}}
root:
  subtree: wait
