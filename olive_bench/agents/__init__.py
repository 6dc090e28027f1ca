"""Every controller behind one :class:`~olive_bench.agents.base.Agent` protocol.

Agents are built from cards (``olive_bench.agents.cards``); this package imports nothing heavy.
"""
