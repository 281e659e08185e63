"""Identification of a plant profile: a job that uses a plant and the control core.

:mod:`.identification` excites a plant by unilateral control and fits the nominal model by least
squares; :mod:`.profile_file` writes the result as ``robots/<robot>/profiles/<name>.toml``. Run by
``retouch-console identify`` (see ``docs/control.md``).
"""
