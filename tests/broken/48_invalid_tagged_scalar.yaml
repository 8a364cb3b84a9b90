# expect: invalid value 'abc'
# at: 5:17
version: 1
root:
  wait: {ticks: !!int abc}
