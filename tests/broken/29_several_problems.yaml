# expect: unsupported version 3
# expect: unknown top-level key 'tick_period' (did you mean 'tick_period_s'?)
# expect: unknown node type 'sequense' (did you mean 'sequence'?)
# expect: parameter 'num_failures' of 'retry' must be >= 1, got 0
# expect: missing required parameter 'message' for 'log'
# expect: unknown blackboard key 'nowhere'
# expect: duplicate key 'seconds'
# at: 9:10
version: 3
tick_period: 0.1
root:
  selector:
    memory: true
    children:
      - sequense: {memory: true, children: [success]}
      - retry: {num_failures: 0, child: failure}
      - log: {level: info}
      - check_blackboard: {key: nowhere, op: exists}
      - wait: {seconds: 1.0, seconds: 2.0}
