# expect: missing 'version'
# at: 3:1
name: no_version
root: success
