# expect: missing required parameter 'memory' for 'sequence'
# at: 6:5
version: 1
root:
  sequence:
    children: [success]
