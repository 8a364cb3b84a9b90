# expect: YAML syntax error: but found another document
# at: 5:1
version: 1
root: success
---
version: 1
root: failure
