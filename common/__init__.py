"""Pieces every package shares: the bad-input error and the line-aware YAML loader."""
