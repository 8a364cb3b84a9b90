# expect: 'name' expects str, got int
# at: 4:7
version: 1
name: 42
root: success
