"""Key expressions of one run: everything lives under ``swingloop/<run-id>/``."""

from __future__ import annotations

import re
import secrets
import time
from dataclasses import dataclass

from swingloop.bus.devices import device as device_row
from swingloop.bus.errors import ParameterError

RUN_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def new_run_id() -> str:
    """A sortable, unique run id: UTC time plus 4 random hex digits."""
    return time.strftime("%Y%m%d-%H%M%S", time.gmtime()) + "-" + secrets.token_hex(2)


def frames_suffix(device: str, ideal_uplink: bool) -> str:
    """:meth:`Keys.frames_for` under the run (what SWINGLOOP_FRAMES says)."""
    return "plant/measurement" if ideal_uplink else f"{device_row(device).name}/measurement"


@dataclass(frozen=True)
class Keys:
    run_id: str

    def __post_init__(self) -> None:
        if not RUN_ID.match(self.run_id):
            raise ParameterError(f"run id {self.run_id!r} must match {RUN_ID.pattern} "
                                 "(letters, digits, '_', '.', '-'; no '/', '*' or '$')")

    @property
    def root(self) -> str:
        return f"swingloop/{self.run_id}"

    @property
    def all(self) -> str:
        """Every key of the run (what the recorder subscribes to)."""
        return f"{self.root}/**"

    @property
    def measurement(self) -> str:
        return f"{self.root}/plant/measurement"

    def delivered(self, device: str) -> str:
        """The frames as one device's impaired uplink delivers them (bus.channel)."""
        device_row(device)
        return f"{self.root}/{device}/measurement"

    def frames_for(self, device: str, ideal_uplink: bool) -> str:
        """The key a device's controller reads its frames from: the plant's own measurement
        key when its uplink is ideal, else :meth:`delivered`."""
        return f"{self.root}/{frames_suffix(device, ideal_uplink)}"

    @property
    def state(self) -> str:
        return f"{self.root}/plant/state"

    @property
    def phasors(self) -> str:
        """The bus-M phasors for the synchrophasor server (bus.messages.Phasors)."""
        return f"{self.root}/plant/phasors"

    @property
    def timing(self) -> str:
        return f"{self.root}/plant/timing"

    def command(self, device: str) -> str:
        """Commands of one device of the table (an unknown name is a ParameterError)."""
        device_row(device)
        return f"{self.root}/{device}/command"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    def alive(self, node: str) -> str:
        """Liveliness token of one node (plant, smes, sssc, recorder, viewer)."""
        return f"{self.root}/alive/{node}"

    @property
    def alive_all(self) -> str:
        return f"{self.root}/alive/*"
