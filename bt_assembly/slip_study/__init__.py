"""The slip study: the research pipeline behind the shipped slip detectors.

Datasets (:mod:`.datasets`: the rig grid; :mod:`.experimental`: the paper's experimental set,
one instance of it :mod:`.experimental_instance`; :mod:`.task_data`: pushes recorded in the
assembly task; the sharded sets made by one machinery, :mod:`.sharded`, in one on-disk format,
:mod:`.shard_format`), per-sample labels (:mod:`.labels`),
training and evaluation (:mod:`.training`, :mod:`.metrics`), the paper's report and what the
tags allow (:mod:`.report`, :mod:`.feasibility`, :mod:`.ablation`). ``bt-assembly slip
generate | train | report`` and the ``bench/slip_*`` scripts drive it.

The rule: the study imports the runtime (:mod:`bt_assembly.slip`: the detectors it trains,
the windows and aggregators it evaluates), never the other way round, so a tree that runs a
detector loads none of this.
"""
