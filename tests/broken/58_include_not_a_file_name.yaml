# expect: include expects a file name or {file: FILE, subtree: NAME, name: NAME}
# at: 5:12
version: 1
root:
  include: [includes/library.yaml]
