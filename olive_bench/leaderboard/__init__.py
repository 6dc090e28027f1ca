"""Leaderboard entries: schema, build, validation and rendering."""
