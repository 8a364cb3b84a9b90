# expect: unknown node type 'sequense' (did you mean 'sequence'?)
version: 1
root:
  sequense:
    memory: true
    children: [success]
