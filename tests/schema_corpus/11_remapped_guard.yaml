version: 1
scene: assembly
plugins:
  slip_detector: {name: heuristic, params: {factor: 2.5}}
  slip_aggregator: {name: vote, params: {window: 10, threshold: 7}}
blackboard: {black_settled: true}
root:
  selector:
    memory: true
    children:
      - slip_guard: {remap: {grasp_settled: black_settled, slip_declared: "{black_slip}"}}
      - log: {message: "declared {black_slip}"}
