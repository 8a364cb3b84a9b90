# expect: unsupported YAML tag 'tag:yaml.org,2002:python/object/apply:os.system'
# at: 8:12
# No code runs either way (the safe loader is used); the tag must be reported, not dropped.
version: 1
root:
  set_blackboard:
    key: payload
    value: !!python/object/apply:os.system ["echo pwned"]
