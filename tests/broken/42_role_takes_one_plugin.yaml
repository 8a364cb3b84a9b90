# expect: role 'slip_detector' takes one plugin, got a list
# at: 5:18
version: 1
plugins:
  slip_detector: [lstm, threshold]
root: success
