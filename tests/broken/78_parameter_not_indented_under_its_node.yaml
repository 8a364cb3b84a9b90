# expect: got a mapping with 2 keys ('log', 'message'): 'message' is a parameter of 'log': indent it under 'log'
# at: 8:9
version: 1
root:
  sequence:
    memory: true
    children:
      - log:
        message: a
