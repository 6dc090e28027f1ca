"""Physics and physiology of the simulated user and the exoskeleton: no Gymnasium, no torch."""

from olive_bench.sim import native as _native  # noqa: F401  (chooses compiled or Python modules, first)
