# expect: parameter 'fraction' of fault 'depth_holes' must be <= 1.0, got 2.0
# at: 5:40
version: 1
faults:
  - depth_holes: {at_s: 0.0, fraction: 2.0}
root: success
