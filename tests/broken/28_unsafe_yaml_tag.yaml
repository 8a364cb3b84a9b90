# expect: unsupported YAML tag 'tag:yaml.org,2002:python/name:os.system'
# at: 7:14
# The safe loader never resolves Python tags; the loader reports the tag instead of dropping it.
version: 1
root:
  log:
    message: !!python/name:os.system ""
