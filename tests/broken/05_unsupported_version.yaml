# expect: unsupported version 2
# at: 3:10
version: 2
root: success
