# expect: 'success' is a node of its own: start a new list item with '- success'
# at: 8:9
version: 1
root:
  sequence:
    memory: true
    children:
      - log: {message: a}
        success: {}
