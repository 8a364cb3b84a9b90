version: 1
blackboard: {grip_n: 5.685, n: 2, target: red}
root:
  sequence:
    memory: true
    children:
      - log: {message: "grip {grip_n:.1f} N on {target}", level: warning}
      - wait: {ticks: "{n}"}
      - set_blackboard: {key: pair, value: ["{target}", blue]}
