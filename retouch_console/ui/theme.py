"""The console's colours, shared by the scene, the force bars and the plots.

One colour per unit, so that the leader's ghost, its force bar and its plot line read as one
thing: leader (recorded) blue, follower dark grey, editor magenta (an orange ghost read as tan over
the grey follower). Colours are 0-255 RGB.
"""

from __future__ import annotations

LEADER_RGB = (40, 120, 230)
FOLLOWER_RGB = (70, 72, 80)
EDITOR_RGB = (200, 30, 170)  # magenta: apart from the grey follower and the blue leader
COMPARE_RGB = (20, 150, 60)  # green: the second recording of a comparison
PREVIEW_RGB = (150, 185, 240)
CURSOR_RGB = (210, 30, 60)

#: Opacity of the translucent arms (0..1): visible over the follower, never hiding it.
GHOST_OPACITY = 0.38
#: How much darker a ghost's "dark" parts are than its "white" parts, so the links stay legible.
GHOST_DARK_SHADE = 0.6


def hex_rgb(rgb: tuple[int, int, int]) -> str:
    """``(r, g, b)`` 0-255 as a CSS hex colour ``#rrggbb``."""
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def css_rgba(rgb: tuple[int, int, int], alpha: float = 1.0) -> str:
    """``(r, g, b)`` 0-255 and an alpha 0..1 as a CSS ``rgba(...)`` colour."""
    return f"rgba({rgb[0]}, {rgb[1]}, {rgb[2]}, {alpha:g})"
