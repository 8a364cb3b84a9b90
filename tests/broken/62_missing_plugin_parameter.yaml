# expect: missing required parameter 'path' for observers 'jsonl'
# at: 5:15
version: 1
plugins:
  observers: [jsonl]
root: success
