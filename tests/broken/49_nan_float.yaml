# expect: parameter 'seconds' of 'wait' expects a finite float, got nan
# at: 5:19
version: 1
root:
  wait: {seconds: .nan}
