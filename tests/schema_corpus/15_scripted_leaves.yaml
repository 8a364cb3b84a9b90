version: 1
root:
  selector:
    memory: true
    children:
      - scripted: {name: flaky, script: "running*2,failure"}
      - scripted: {script: success}
