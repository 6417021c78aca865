"""Bags and offline runs: evaluate recorded bags against the offline loop, export an offline run as a bag."""
