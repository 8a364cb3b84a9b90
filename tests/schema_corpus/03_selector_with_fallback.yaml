version: 1
root:
  selector:
    memory: false
    children:
      - check_blackboard: {key: done, op: truthy}
      - set_blackboard: {key: done, value: true}
blackboard: {done: false}
