# expect: scene: unknown scene 'kitchen'
# at: 4:8
version: 1
scene: kitchen
root: success
