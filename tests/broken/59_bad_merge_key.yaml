# expect: expected a mapping or list of mappings for merging
# at: 6:5
version: 1
root:
  sequence:
    <<: 5
    memory: true
    children: [success]
