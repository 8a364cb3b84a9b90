# expect: unknown node type 'sequense' (did you mean 'sequence'?)
# at: 5:3
version: 1
root:
  sequense:
    memory: true
    children: [success]
