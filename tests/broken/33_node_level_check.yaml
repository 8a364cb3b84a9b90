# expect: 'wait': give exactly one of 'ticks' and 'seconds'
# at: 5:9
version: 1
root:
  wait: {ticks: 2, seconds: 0.5}
