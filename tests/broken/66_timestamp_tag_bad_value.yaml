# expect: invalid value 'tomorrow'
# at: 5:18
version: 1
root:
  log: {message: !!timestamp tomorrow}
