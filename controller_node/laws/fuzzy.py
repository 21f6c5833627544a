"""The paper's fuzzy laws (registered as ``fuzzy``): the SMES law on the (delta, omega)
plane, limited to the rating circle, and the SSSC law on the transient energy function.

Their settings stay in the device sections (``[smes] k_omega, gamma_deg, table, resolution``;
``[sssc] V_n, resolution``) where the first scenarios put them; the rule tables are data
(``controller_node/rules/*.toml``).
"""

from __future__ import annotations

from typing import Any

from controller_node.laws.fuzzy_smes import SmesController, smes_setup
from controller_node.laws.fuzzy_sssc import SsscController, sssc_setup
from swingloop.bus.messages import Frame
from swingloop.bus.scenario import Scenario

_BUILD = {"smes": lambda scn: SmesController(smes_setup(scn)),
          "sssc": lambda scn: SsscController(sssc_setup(scn))}


class Fuzzy:
    """The paper's Mamdani laws (settings in [smes] and [sssc], rules in controller_node/rules)."""

    DEVICES = tuple(_BUILD)

    def __init__(self, scenario: Scenario, device: str) -> None:
        self.impl = _BUILD[device](scenario)
        self.step = self.impl.step  # type: ignore[method-assign]  # one call less per frame
        self.initial_state = self.impl.initial_state  # type: ignore[method-assign]

    def initial_state(self) -> Any:
        return self.impl.initial_state()

    def kernel(self) -> Any:
        """The compiled form (None where the settings have none)."""
        return self.impl.kernel()

    def step(self, state: Any, frame: Frame, dt: float) -> tuple[Any, ...]:
        return self.impl.step(state, frame, dt)
