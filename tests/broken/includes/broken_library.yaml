# Helper of 60_error_inside_included_file.yaml (not a test case itself): has an unknown node type.
version: 1
root:
  selector:
    memory: true
    children: [succes]
