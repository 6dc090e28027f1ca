"""olive-bench: a benchmark suite for online-adaptive control of hip exoskeletons.

Importing the package registers every environment ID with Gymnasium (``olive_bench/HipExo-...-v0``).
"""

from olive_bench import native as _native  # noqa: F401  (compiled or Python modules: chosen before any is imported)
from olive_bench.envs.registration import register_all

__version__ = "0.1.0"
register_all()
