# expect: a composite needs at least one child, has none
version: 1
root:
  selector: {memory: false, children: []}
