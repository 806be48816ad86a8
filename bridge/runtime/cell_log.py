"""What the log says of the load cells the loads show failing (runtime/load_checks.py) and of
nobody standing on the slippers: one line when it starts and one when it ends, always (the
log's repeat filter never holds these back)."""

from __future__ import annotations

import logging

from bridge.runtime.pipeline import Pipeline

log = logging.getLogger("bridge.runtime.service")


class CellLog:
    def __init__(self) -> None:
        self._reasons: dict[int, str] = {}   # what was last logged of the load checks
        self._occupied = True

    def tell(self, pipeline: Pipeline) -> None:
        """After a pipeline step: log what changed."""
        checks = pipeline.checks
        if checks is None:
            return
        reasons = checks.reasons
        if reasons != self._reasons:
            if reasons:
                log.warning("load cells: %s", pipeline.describe_cells(), extra={"always": True})
            else:
                log.info("load cells: every cell reads as a working one again",
                         extra={"always": True})
            self._reasons = reasons
        if checks.occupied != self._occupied:
            self._occupied = checks.occupied
            log.info("somebody stands on the slippers" if checks.occupied else
                     "nobody stands on the slippers: nothing moves the avatar",
                     extra={"always": True})
