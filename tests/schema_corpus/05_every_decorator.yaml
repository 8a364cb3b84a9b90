version: 1
root:
  sequence:
    memory: true
    children:
      - inverter: {child: failure}
      - retry: {num_failures: 2, child: success}
      - repeat: {num_success: 2, child: success}
      - timeout: {seconds: 1.0, child: success}
      - one_shot: {policy: on_successful_completion, child: success}
      - failure_is_success: {child: failure}
      - success_is_failure: {child: {inverter: {child: success}}}
      - running_is_success: {child: running}
