"""The comparison harness: cases x methods x starts -> long-form rows -> report.

``python -m comparisons main`` computes the default comparison on this machine into
``results/local/main`` (not committed), writes its report ``results/local/README.md``
and prints the headline table; ``python -m comparisons report`` rebuilds the committed
reference report ``results/README.md`` and its figures from the committed tables
(``results/main``, ``results/sweep``, ``results/heavy``, ``results/weights``, written by
``main --publish`` and ``run --preset NAME``). ``python -m comparisons run`` without a
preset writes a scratch table, ``results/local/scratch``. Every run is one row
(failures, timeouts and skips included); every argument is checked before anything runs.
"""

from .judge import JudgeSettings, judge
from .methods import ConfigError, MethodSpec, parse_method
from .store import Store

__all__ = ["JudgeSettings", "judge", "MethodSpec", "parse_method", "Store", "ConfigError"]
