"""Controllers as the application composes them: a Python law through the controller's own
answer path, or an external process, each as a responder (measurement payload -> command
payload) for replay and the conformance check."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable

from controller_node.runner import Answerer, Runner
from swingloop.bus.scenario import Scenario
from swingloop.external import ExternalController

Responder = Callable[[bytes], "bytes | None"]


def law_responder(device: str, law: str | None = None) -> Callable[[Scenario], Responder]:
    """A factory of responders running ``law`` (default: the scenario's) for ``device``,
    answering as a lockstep controller node does."""

    def make(scn: Scenario) -> Responder:
        return Answerer(Runner(scn, device, law=law), clock="lockstep").handle

    return make


def external_responder(device: str, command: str, stack: contextlib.ExitStack
                       ) -> Callable[[Scenario], Responder]:
    """A factory of responders that ask an external controller process (started on a private
    loopback router for the scenario, stopped when ``stack`` closes)."""

    def make(scn: Scenario) -> Responder:
        ext = stack.enter_context(ExternalController(device, command, scn))
        last = [-1]

        def respond(payload: bytes) -> bytes | None:
            seq = json.loads(payload)["seq"]
            last[0] = seq
            answer, _ = ext.ask(payload, seq, timeout=scn.bus.answer_timeout,
                                resend_after=scn.bus.resend_after)
            return answer

        stack.callback(lambda: ext.end(last[0]))
        return respond

    return make
