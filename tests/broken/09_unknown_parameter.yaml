# expect: unknown parameter 'tiks' for 'wait' (did you mean 'ticks'?)
# at: 5:10
version: 1
root:
  wait: {tiks: 2}
