"""Weights from the learner swapped into an acting agent between two steps: a double buffer.

An offered message goes in the first slot, where the newest wins (one not yet decoded is
dropped). A thread of its own takes it from there, checks its config hash against the agent's
(learner and actor must run the same config) and decodes it (core.runtime.weights_codec: format and
checksum), so control never waits for a decode; the tensors then wait in the second slot until
`apply()` swaps them in between two steps (Agent.load_acting_weights checks names and shapes).
A refused message is counted (`counts["weights_refused"]`) and logged, and the weights in use
stay; an applied one is counted (`counts["weights_applied"]`) and its version kept.

An offered message has the fields of myoe_msgs/PolicyWeights that matter here: version,
config_hash, payload, checksum, format.
"""

from __future__ import annotations

import threading
from typing import Any

from myoe_agent.core.runtime import weights_codec


class WeightSwap:
    """The two slots and the decoding thread; see the module docstring."""

    def __init__(self, agent: Any, counts: dict, log: Any) -> None:
        self.agent, self.counts, self.log = agent, counts, log
        self.version = 0  # of the weights in use (0: the agent's own initialisation)
        self._offered: Any = None
        self._decoded: tuple[int, dict] | None = None
        self._lock = threading.Lock()
        self._wake = threading.Condition()
        self._closing = False
        self._thread = threading.Thread(target=self._decode_loop, name="weights", daemon=True)
        self._thread.start()

    def offer(self, msg: Any) -> None:
        """Hand a message to the decoding thread (the newest wins); returns at once."""
        with self._wake:
            self._offered = msg
            self._wake.notify()

    def _decode_loop(self) -> None:
        while True:
            with self._wake:
                while self._offered is None and not self._closing:
                    self._wake.wait()
                if self._closing:
                    return
                msg, self._offered = self._offered, None
            self.decode(msg)

    def decode(self, msg: Any) -> None:
        """Check and decode one message into the second slot, or refuse it."""
        try:
            if msg.config_hash != self.agent.config_hash:
                raise weights_codec.WeightsError(
                    f"config hash {msg.config_hash[:12]} is not this actor's "
                    f"{self.agent.config_hash[:12]} (learner and actor run different configs)")
            tensors = weights_codec.decode(bytes(msg.payload), msg.checksum, msg.format)
        except weights_codec.WeightsError as err:
            self._refuse(msg.version, err)
            return
        with self._lock:
            self._decoded = (msg.version, tensors)

    def apply(self) -> bool:
        """Swap the decoded weights in, if any wait; True when the version changed."""
        with self._lock:
            decoded, self._decoded = self._decoded, None
        if decoded is None:
            return False
        version, tensors = decoded
        try:
            self.agent.load_acting_weights(tensors)
        except ValueError as err:
            self._refuse(version, err)
            return False
        self.version = version
        self.counts["weights_applied"] += 1
        return True

    def _refuse(self, version: int, err: Exception) -> None:
        self.counts["weights_refused"] += 1
        self.log.error(f"weights v{version} refused: {err}; keeping v{self.version}")

    def close(self) -> None:
        """End the decoding thread (what is offered and not decoded is dropped)."""
        with self._wake:
            self._closing = True
            self._wake.notify()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
