# expect: unknown key 'prams' in the observers choice (expected 'name' and 'params')
# at: 6:53
version: 1
plugins:
  observers:
    - {name: jsonl, params: {path: runs/log.jsonl}, prams: {}}
root: success
