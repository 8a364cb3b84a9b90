# expect: a tree file is a mapping
# at: 3:1
- version: 1
- root: success
