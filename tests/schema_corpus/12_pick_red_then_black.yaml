version: 1
scene: assembly
plugins: {vision: oracle}
root:
  sequence:
    memory: true
    children:
      - detect_blocks: {required: [red], remap: {blocks: red_blocks}}
      - detect_blocks: {name: again, required: [black, blue]}
      - log: {message: "red at {red_blocks}"}
