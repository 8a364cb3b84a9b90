# expect: fault: unknown fault 'tugg' (did you mean 'tug'?)
# at: 5:5
version: 1
faults:
  - tugg: {at_s: 1.0}
root: success
