"""Suite data: users, terrains and devices (TOML), shipped as package data."""
