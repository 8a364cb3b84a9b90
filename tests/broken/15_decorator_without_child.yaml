# expect: decorator 'retry' needs exactly one child in 'child'
# at: 5:10
version: 1
root:
  retry: {num_failures: 2}
