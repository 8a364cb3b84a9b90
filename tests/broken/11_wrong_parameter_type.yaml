# expect: parameter 'ticks' of 'wait' expects int, got str 'two'
# at: 5:17
version: 1
root:
  wait: {ticks: two}
