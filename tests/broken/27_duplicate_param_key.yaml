# expect: duplicate key 'ticks' (first defined at line 5)
# at: 6:10
version: 1
root:
  wait: {ticks: 2,
         ticks: 3}
