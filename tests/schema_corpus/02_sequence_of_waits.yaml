version: 1
name: waits
tick_period_s: 0.1
root:
  sequence:
    memory: true
    children: [{wait: {ticks: 2}}, {wait: {seconds: 0.5}}, success]
