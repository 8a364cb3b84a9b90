# expect: invalid status script step 'running*0'
# at: 5:13
version: 1
root:
  scripted: {script: "running*0,success"}
