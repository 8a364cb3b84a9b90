# expect: unknown node type 'logg' (did you mean 'log'?)
# at: 10:11
version: 1
subtrees:
  # kept for later, never referenced: still read, so the typo is found now
  unused:
    sequence:
      memory: true
      children:
        - logg: {message: hi}
root:
  success: {}
