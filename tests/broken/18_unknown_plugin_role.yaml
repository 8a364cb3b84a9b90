# expect: unknown plugin role 'slip_detectr' (did you mean 'slip_detector'?)
# at: 5:3
version: 1
plugins:
  slip_detectr: lstm
root: success
