"""The comparison harness: cases x methods x starts -> long-form rows -> report.

``python -m comparisons run`` stores one row per run (failures, timeouts and skips
included) in ``results/<table>/``; ``python -m comparisons report`` rebuilds
``results/README.md`` and its figures from the stored tables alone.
"""

from .judge import JudgeSettings, judge
from .methods import MethodSpec, parse_method
from .store import Store

__all__ = ["JudgeSettings", "judge", "MethodSpec", "parse_method", "Store"]
