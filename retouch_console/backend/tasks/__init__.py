"""Tasks the follower performs in simulation: scenes, success detectors, scripted operators.

The one task so far is the paper's test-tube transfer (:mod:`.tube_transfer.toml`), used to
reproduce its success-rate table (``retouch-console evaluate``).
"""
