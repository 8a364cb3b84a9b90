# expect: parameter 'ticks' of 'wait' expects int, got str 'two'
version: 1
root:
  wait: {ticks: two}
