# expect: YAML syntax error
# at: 6:1
version: 1
root:
  sequence:
	memory: true
    children: [success]
