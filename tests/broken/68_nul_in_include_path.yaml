# expect: NUL character
# at: 5:12
version: 1
root:
  include: "includes/library.yaml\0"
