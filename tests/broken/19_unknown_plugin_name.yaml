# expect: observers: unknown observer 'jsonlog' (did you mean 'jsonl'?)
# at: 5:15
version: 1
plugins:
  observers: [jsonlog]
root: success
