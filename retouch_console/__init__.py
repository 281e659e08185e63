"""retouch-console: edit four-channel bilateral recordings by Motion ReTouch, in the browser."""

__version__ = "0.1.0"
