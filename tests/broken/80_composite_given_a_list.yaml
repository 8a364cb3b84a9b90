# expect: parameters of 'sequence' must be a mapping, got list (its children go under 'children': 'sequence: {memory: ..., children: [...]}')
# at: 5:13
version: 1
root:
  sequence: [success, running]
