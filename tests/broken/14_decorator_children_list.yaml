# expect: decorator 'inverter' takes exactly one child, in 'child'; got 'children' with 2
# at: 6:5
version: 1
root:
  inverter:
    children: [success, failure]
