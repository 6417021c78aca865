"""What the two foreign processes (foreign_client.py, foreign_plant.py) share; like them, it imports nothing of
quad_gpebo_control or quad_sim (each runs as a script, this file beside it)."""

import argparse


def stamp_ns(msg) -> int:
    """A stamped message's header stamp in ns."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def parser() -> argparse.ArgumentParser:
    """The options both take: ``--namespace`` (default /quad) and ``--out`` (the JSON they write)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--namespace", default="/quad")
    ap.add_argument("--out", required=True)
    return ap
