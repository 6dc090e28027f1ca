"""Agent cards (TOML) and the small files they need, shipped as package data."""
