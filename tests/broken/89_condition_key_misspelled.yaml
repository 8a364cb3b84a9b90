# expect: unknown parameter 'skipif' for 'success' (did you mean 'skip_if'?)
# at: 5:13
version: 1
root:
  success: {skipif: "true"}
