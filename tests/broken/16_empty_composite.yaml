# expect: a composite needs at least one child, has none
# at: 5:13
version: 1
root:
  selector: {memory: false, children: []}
