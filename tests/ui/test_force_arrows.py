"""Force arrows: their scale in N, the label, and the checkbox that hides and shows them."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from retouch_console.robot import load_robot
from retouch_console.ui.force_arrows import MAX_LENGTH, METRES_PER_NEWTON, ForceArrows, arrow_tip
from tests.ui.conftest import free_port


def test_an_arrow_is_its_force_in_newtons_times_the_scale_up_to_the_longest():
    position = np.array([0.1, 0.2, 0.3])
    tip = arrow_tip(position, np.array([0.0, 3.0, 0.0]))
    assert tip == pytest.approx(position + [0.0, 3.0 * METRES_PER_NEWTON, 0.0])
    far = arrow_tip(position, np.array([100.0, 0.0, 0.0]))
    assert np.linalg.norm(far - position) == pytest.approx(MAX_LENGTH)


@pytest.fixture
def arrows():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        yield ForceArrows(server, load_robot(), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    finally:
        server.stop()


def test_the_checkbox_hides_the_arrows_and_shows_them_again_at_once(arrows):
    config = load_robot()
    angles = np.zeros(config.n_joints)
    angles[1], angles[3] = 0.4, -1.2
    torques = np.zeros(config.n_joints)
    torques[1], torques[3] = 1.5, 0.6
    position, force = arrows.force.at(angles, torques)
    assert np.linalg.norm(force) > 0.5
    arrows.update({"leader": (angles, torques)})
    arrow, label = arrows.handles["leader"]
    assert label.name.endswith("leader_newtons")
    arrows.set_visible(False)
    assert arrows.handles == {}
    arrows.update({"leader": (angles, torques)})  # hidden: nothing drawn
    assert arrows.handles == {} and np.allclose(arrows.forces["leader"], force)
    arrows.set_visible(True)
    arrows.update({"leader": (angles, torques)})  # the same force: drawn again all the same
    assert "leader" in arrows.handles
