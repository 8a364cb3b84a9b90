# expect: a node is a one-key mapping 'type: {parameters}' or a type name, got a mapping with 2 keys
# at: 8:9
version: 1
root:
  sequence:
    memory: true
    children:
      - success: {}
        failure: {}
