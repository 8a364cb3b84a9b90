# expect: unknown blackboard key 'cuont' (did you mean 'count'?): no initial value in 'blackboard' and no node writes it
# at: 6:25
version: 1
blackboard: {count: 0}
root:
  success: {success_if: "cuont > 1"}
