"""Block detection: rendered YOLO-OBB datasets, training, pose from oriented boxes and depth."""

import os as _os

# torch's OpenMP threads busy-wait by default; on a shared 2-core machine a waiting thread that
# is descheduled stalls the others, and a training step with 2 threads was measured 5-10x
# slower than with 1. Passive waiting removes that (2 threads: 2.3-3 s per batch of 16 at
# 320 px instead of 14-26 s). It only takes effect if set before torch is first imported.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
