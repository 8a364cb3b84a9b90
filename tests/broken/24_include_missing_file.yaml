# expect: cannot include 'includes/does_not_exist.yaml': no such file
# at: 5:12
version: 1
root:
  include: {file: includes/does_not_exist.yaml}
