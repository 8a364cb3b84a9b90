"""The assembly task's dimensions: the blocks, the holding height, the corrective back-off.

One place for the numbers that the blocking script (:mod:`.scripted`), the calibration, the
task nodes (:mod:`bt_assembly.behaviours`) and the slip study's recordings all plan with; the
scene itself (:mod:`.world`) builds the blocks to these sizes.
"""

BLOCK_HALF_LENGTH_M = 0.075
BLOCK_WIDTH_M = 0.04

#: Block length (m): the blocks are 0.15 x 0.04 x 0.04 m.
BLOCK_LENGTH_M = 2 * BLOCK_HALF_LENGTH_M

HOLD_HEIGHT_M = 0.022  # TCP height while the held block slides just above the table
BACK_OFF_M = 0.08  # the paper's corrective back-off
