# expect: tree file is not UTF-8 text
# at: 1:1
version: 1
name: café
root: success
