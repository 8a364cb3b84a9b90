# Helper of 23_include_cycle.yaml (not a test case itself): includes it back.
version: 1
root:
  include: ../23_include_cycle.yaml
