"""The tables of a scenario whose plant is a PSS/E case (``[plant] model = "psse"``):
``[plant.case]`` (the files), ``[plant.event]`` (the disturbance) and ``[plant.facts]``
(where the devices sit and how the frame splits the device bus's branches).

Branch names are the case's own, as ``swingloop case`` lists them: ``I-J:CKT`` for a line
(``7-8:2``), with the kind in front where it matters (``line 7-8:2``, ``xfmr 1-5:1``); a list
is the names joined by commas.
"""

from __future__ import annotations

from dataclasses import dataclass

from swingloop.bus.params import Group, param
from swingloop.pssenet.loads import LOAD_MODELS


@dataclass(frozen=True)
class CaseParams(Group):
    """The case: a PSS/E RAW power-flow file and its DYR dynamic data."""

    SECTION = "plant.case"
    raw: str = param("", unit="-", status="setting",
                     info="the RAW file (revision 32, 33 or 34), relative to the scenario "
                          "file")
    dyr: str = param("", unit="-", status="setting",
                     info="the DYR file, relative to the scenario file (GENCLS, GENROU or "
                          "GENSAL machines with their exciters, governors and "
                          "stabilisers: docs/NETWORKS.md)")
    loads: str = param("z", unit="-", status="setting", choices=tuple(LOAD_MODELS),
                       info="the loads in the time domain: " + "; ".join(
                           f"{k}, {v}" for k, v in LOAD_MODELS.items())
                       + " (docs/MODEL.md, Loads)")
    load_v_min: float = param(0.8, unit="pu", lo=0, hi=1, status="setting",
                              info="with loads = zip, below this bus voltage a load's "
                                   "constant-power and constant-current parts are the "
                                   "admittances they are at it (ANDES's PQ vmin, which "
                                   "ANDES 2.0 applies in the power flow only; 0: never "
                                   "converted, as ANDES's time domain)")


@dataclass(frozen=True)
class EventParams(Group):
    """The disturbance: a three-phase fault at a bus through r_f + j x_f, from
    ``fault.t_fault`` for ``fault.clear`` seconds, and the named
    branches opened when it clears."""

    SECTION = "plant.event"
    bus: int = param(0, unit="-", lo=0, hi=999999, status="setting",
                     info="faulted bus, the case's number (0: none named; required when "
                          "fault.enabled)")
    trip: str = param("none", unit="-", status="setting",
                      info="branches opened at clearing, joined by commas (none: a "
                           "self-clearing fault)")
    r_f: float = param(0.0, unit="pu", lo=0, hi=10, status="setting",
                       info="fault resistance")
    x_f: float = param(1e-4, unit="pu", lo=0, lo_open=True, hi=10, status="setting",
                       info="fault reactance (ANDES's default for a bolted fault)")


@dataclass(frozen=True)
class FactsParams(Group):
    """Where the devices are: the SMES at bus M, the SSSC in a line at M (on either side);
    the frame measured at M, side A the branches listed (default: the SSSC's line and those
    parallel to it), side B every other branch at M. Name as side A the branches power
    comes in by, so that P_A > 0 as in the laws' single-machine model."""

    SECTION = "plant.facts"
    bus: int = param(0, unit="-", lo=0, hi=999999, status="setting",
                     info="bus M, the case's number: the SMES's bus and the frame's")
    sssc: str = param("none", unit="-", status="setting",
                      info="the SSSC's branch, one end at M (a line: I-J:CKT); none: no SSSC")
    side_a: str = param("", unit="-", status="setting",
                        info="the branches at M whose flow into M is side A, joined by "
                             "commas ('': the SSSC's branch and its parallels)")
    equivalent: str = param("tables", unit="-", status="setting", choices=("tables", "fit"),
                            info="what the controllers know of the system, the [machine] "
                                 "and [network] tables: tables = as the scenario writes "
                                 "them; fit = fitted along the scenario's uncontrolled "
                                 "fault when the scenario is loaded, and reported")


SECTIONS: dict[str, type[Group]] = {g.SECTION.split(".", 1)[1]: g for g in (
    CaseParams, EventParams, FactsParams)}
