# expect: unknown blackboard key 'nowhere': no initial value in 'blackboard' and no node writes it
# at: 5:39
version: 1
root:
  set_blackboard: {key: pair, value: ["{nowhere}", blue]}
