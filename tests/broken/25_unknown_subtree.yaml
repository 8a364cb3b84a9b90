# expect: unknown subtree 'recovr' (did you mean 'recover'?); available: recover
# at: 7:12
version: 1
subtrees:
  recover: success
root:
  subtree: recovr
