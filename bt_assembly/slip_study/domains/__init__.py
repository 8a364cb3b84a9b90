"""The slip zoo's own domains: four kinds of grasp situation, each with varied mechanics.

Why: the slip detectors learnt on the rig, the xArm set and the task pushes catch a third of the
slips of an independent outside set (other fingers, other loads, disturbances that are not
slip). These domains give detectors grasps whose *mechanics* differ case by case, so they can
be trained across domains and scored leave-one-domain-out. They do not try to copy that outside
set.

- :mod:`.grasp_model`: an object between two compliant fingers at 1 kHz (grip servo, pad
  shear, Stribeck friction, texture, shear-to-normal coupling, flat or curved pads, taper);
- :mod:`.sensor_chain`: the load cell to the 20 Hz stream (bandwidth, averaging or
  decimation, noise, offset, drift, crosstalk, quantization);
- :mod:`.scenario`: a case (mechanics, sensor, schedule of actions) and simulating it into
  labelled 20 Hz arrays;
- the domains, each a module with its physics in its docstring: :mod:`.load_ramp`,
  :mod:`.bursts`, :mod:`.vibration`, :mod:`.disturbed_hold`;
- :mod:`.domain_set`: a domain's set on disk (format ``bt-assembly-slip-domain/1``), read
  back as :class:`~bt_assembly.slip_study.traces.SlipTrace` lists.

:data:`DOMAINS` names them: ``DOMAINS[name].draw(rng, case_id)`` gives a case's
:class:`~.scenario.CaseSpec`; its ``index`` seeds the case generators
(``numpy.random.default_rng([seed, index, case_id])``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from . import bursts, disturbed_hold, load_ramp, vibration
from .scenario import CaseSpec


class Domain(NamedTuple):
    """One domain of the zoo.

    Attributes:
        name: the domain's name.
        index: its place in :data:`DOMAINS`, part of every case generator's seed.
        draw: ``draw(rng, case_id)``: the case drawn from its generator.
        description: one line on what happens in it.
        default_cases: cases in its default set.
    """

    name: str
    index: int
    draw: Callable[[np.random.Generator, int], CaseSpec]
    description: str
    default_cases: int


#: The zoo's domains by name, in index order.
DOMAINS: dict[str, Domain] = {
    module.NAME: Domain(module.NAME, index, module.draw_case, module.DESCRIPTION,
                        module.DEFAULT_CASES)
    for index, module in enumerate((load_ramp, bursts, vibration, disturbed_hold))
}
