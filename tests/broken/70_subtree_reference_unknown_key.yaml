# expect: 'nmae'
# at: 6:32
version: 1
subtrees:
  recover: success
root: {subtree: {ref: recover, nmae: retry_recover}}
