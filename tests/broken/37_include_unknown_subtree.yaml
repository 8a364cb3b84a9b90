# expect: unknown subtree 'recovr' (did you mean 'recover'?)
# at: 5:12
version: 1
root:
  include: {file: includes/library.yaml, subtree: recovr}
