# expect: unknown subtree 'recovr' (did you mean 'recover'?); available: recover
version: 1
subtrees:
  recover: success
root:
  subtree: recovr
