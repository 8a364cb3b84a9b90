# expect: unknown plugin role 'slip_detectr' (did you mean 'slip_detector'?)
version: 1
plugins:
  slip_detectr: lstm
root: success
