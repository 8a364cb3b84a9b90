version: 1
root:
  parallel:
    policy: success_on_selected
    selected: [fast]
    children:
      - wait: {name: fast, ticks: 1}
      - running: {name: spinner}
