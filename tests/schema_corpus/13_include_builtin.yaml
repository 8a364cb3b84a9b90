version: 1
root:
  sequence:
    memory: true
    children:
      - include: builtin:demo
      - success
