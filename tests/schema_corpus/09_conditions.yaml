version: 1
blackboard: {count: 0, pushed_m: 0.0}
root:
  sequence:
    memory: true
    children:
      - log: {message: skipped, skip_if: "pushed_m < 0.04"}
      - success: {on_success: "count = count + 1; seen = true"}
      - failure: {success_if: "count == 1 and seen"}
      - running: {while: "count < 1"}
      - success: {failure_if: "not seen", on_failure: "count = 0"}
