# expect: unsupported YAML tag
version: 1
root:
  log:
    message: !!python/object/apply:os.system ["echo pwned"]
