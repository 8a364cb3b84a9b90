# expect: unknown node type 'succes' (did you mean 'success'?)
# at: 6:16
# also: includes/broken_library.yaml
version: 1
root:
  include: includes/broken_library.yaml
