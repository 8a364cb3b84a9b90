# expect: cannot include 'demo.yaml': no such file (the built-in tree is 'include: builtin:demo')
# at: 5:12
version: 1
root:
  include: demo.yaml
