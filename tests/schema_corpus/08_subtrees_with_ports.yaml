version: 1
subtrees:
  announce:
    log: {message: "now {color}, {count} left"}
blackboard: {left: 3}
root:
  sequence:
    memory: true
    children:
      - subtree: {ref: announce, ports: {color: red, count: "{left}"}}
      - subtree: {ref: announce, name: again, ports: {color: blue, count: 0}}
