# expect: cannot include 'includes/does_not_exist.yaml': No such file or directory
version: 1
root:
  include: {file: includes/does_not_exist.yaml}
