# expect: duplicate key 'ticks' (first defined at line 4)
version: 1
root:
  wait: {ticks: 2,
         ticks: 3}
