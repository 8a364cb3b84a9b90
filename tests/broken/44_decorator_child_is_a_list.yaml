# expect: 'child' of 'retry' takes exactly one node, got a list of 1
# at: 6:12
version: 1
root:
  retry:
    child: [success]
