# expect: a tree file is a mapping
- version: 1
- root: success
