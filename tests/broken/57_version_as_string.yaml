# expect: unsupported version '1'
# at: 3:10
version: "1"
root: success
