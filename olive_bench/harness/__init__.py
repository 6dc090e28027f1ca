"""Benchmark harness: pure metric and aggregate-statistics functions over recorded runs."""
