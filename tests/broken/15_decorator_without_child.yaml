# expect: decorator 'retry' needs exactly one child in 'child'
version: 1
root:
  retry: {num_failures: 2}
