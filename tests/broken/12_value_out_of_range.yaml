# expect: parameter 'num_failures' of 'retry' must be >= 1, got 0
# at: 6:19
version: 1
root:
  retry:
    num_failures: 0
    child: failure
