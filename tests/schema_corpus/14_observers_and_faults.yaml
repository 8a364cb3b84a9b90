version: 1
scene: {name: assembly, params: {randomize: false}}
plugins:
  observers: [{name: jsonl, params: {path: runs/corpus.jsonl}}]
blackboard: {grasp_settled: false}
faults:
  - load_cell_stuck: {when: grasp_settled, after_s: 1.0}
  - camera_black: {at_s: 2.0, duration_s: 0.5}
root: success
