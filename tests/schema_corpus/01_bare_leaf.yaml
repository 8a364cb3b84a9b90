version: 1
root: success
