# expect: unknown parameter 'tiks' for 'wait' (did you mean 'ticks'?)
version: 1
root:
  wait: {tiks: 2}
