# expect: YAML syntax error: this line's indentation matches no block above it
# at: 10:6
version: 1
root:
  sequence:
    memory: true
    children:
      - log: {message: a}
      # one space short of the item above
     - log: {message: b}
