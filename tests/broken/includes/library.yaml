# Helper of the include cases (not a test case itself): a valid file with subtrees.
version: 1
blackboard: {attempts: 0}
subtrees:
  recover:
    sequence:
      memory: true
      children:
        - log: {message: "recovering, attempt {attempts}"}
        - set_blackboard: {key: attempts, value: 1}
root: success
