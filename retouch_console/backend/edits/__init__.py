"""Edits of recordings: pure array transforms (speed-up, what a ReTouch records).

No I/O: the store applies them to recordings, the recorded leader to its replay.
"""
