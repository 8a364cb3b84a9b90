# expect: YAML syntax error
version: 1
root:
  sequence:
	memory: true
    children: [success]
