"""Versioned, fixed score references of the leaderboards (JSON), shipped as package data."""
