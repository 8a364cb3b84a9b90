# expect: unknown parameter 'pth' for observers 'jsonl' (did you mean 'path'?)
# at: 5:38
version: 1
plugins:
  observers: [{name: jsonl, params: {pth: runs/log.jsonl}}]
root: success
