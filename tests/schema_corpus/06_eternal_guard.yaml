version: 1
blackboard: {ok: true}
root:
  eternal_guard:
    condition: {check_blackboard: {key: ok, op: truthy}}
    child: {wait: {ticks: 3}}
