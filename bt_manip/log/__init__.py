"""Run logs: rerun recordings and per-tick traces."""
