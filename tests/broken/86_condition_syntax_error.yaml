# expect: 'skip_if' of 'log': 'count >': syntax error: invalid syntax
# at: 5:31
version: 1
root:
  log: {message: hi, skip_if: "count >"}
