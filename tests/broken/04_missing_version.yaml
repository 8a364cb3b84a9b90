# expect: missing 'version'
name: no_version
root: success
