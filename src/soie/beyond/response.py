"""Best responses of the two-agent SOIE (moved to the core: :mod:`soie.responses`).

Re-exported here for code that imports ``soie.beyond.response``.
"""

from __future__ import annotations

from soie.responses import best_responses, best_responses_near

__all__ = ["best_responses", "best_responses_near"]
