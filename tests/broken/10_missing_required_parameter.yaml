# expect: missing required parameter 'memory' for 'sequence'
version: 1
root:
  sequence:
    children: [success]
