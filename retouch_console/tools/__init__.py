"""The tools room: benchmarks, the documentation's screenshots, synthetic data, the physics proof.

Nothing in the product imports this room; each tool reaches the product through its doors and
public hooks only, and runs as ``retouch-console bench NAME`` (``commands/bench.py`` lists them)
or, for the screenshots, ``python -m retouch_console.tools.screenshots``.
"""
