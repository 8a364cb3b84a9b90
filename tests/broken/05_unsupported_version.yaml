# expect: unsupported version 2
version: 2
root: success
