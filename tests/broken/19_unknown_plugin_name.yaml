# expect: observers: unknown observer 'jsonlog' (did you mean 'jsonl'?)
version: 1
plugins:
  observers: [jsonlog]
root: success
