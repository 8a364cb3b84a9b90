# expect: parameter 'required' of 'detect_blocks': item 1 expects str, got int 3
# at: 8:42
version: 1
scene: {name: assembly}
plugins: {vision: oracle}
blackboard: {target: red}
root:
  detect_blocks: {required: ["{target}", 3]}
