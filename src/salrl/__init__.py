"""salrl: Self-corrective Apprenticeship Learning and its baselines.

See the README for the quickstart and ``docs/`` for the user guide. The thesis this package
implements is cited throughout as "the seed"; equation and algorithm numbers refer to it.
"""

from __future__ import annotations

__version__ = "0.1.0"

from salrl import envs as _envs  # noqa: F401  (registers the Gymnasium environments)
