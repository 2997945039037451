"""Leaf skills. Each file holds one skill: its spec (the YAML fields) and its behaviour."""
