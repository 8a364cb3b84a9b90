# expect: unknown include parameter 'subtre' (did you mean 'subtree'?)
# at: 5:42
version: 1
root:
  include: {file: includes/library.yaml, subtre: recover}
