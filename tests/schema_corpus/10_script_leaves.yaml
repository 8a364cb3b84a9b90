version: 1
blackboard: {attempts: 0, grip: gentle}
root:
  sequence:
    memory: true
    children:
      - script: {code: "attempts = attempts + 1; firm = attempts > 1"}
      - selector:
          memory: true
          children:
            - script_condition: {code: "firm or grip == 'gentle'"}
            - script: {code: "grip = 'firm'"}
