# Uses the example plugin's `count_up` node: install the plugin first
# (pip install ./examples/bt-assembly-example-plugin), then
#   bt-assembly run examples/bt-assembly-example-plugin/trees/count.yaml
version: 1
name: count
description: Count to three with the example plugin's count_up node, then report.
blackboard:
  count: 0

root:
  sequence:
    name: count_to_three
    memory: true
    children:
      - count_up: {key: count, target: 3}
      - log: {message: "counted to {count}"}
      - check_blackboard: {name: reached_three, key: count, op: "==", value: 3}
