"""A segment ReTouch in the engine: the window's recorded leader at the edit speed, the α of
every tick, Stop inside the segment, and the editor kept by its virtual hand at α = 1.

The rules (the α schedule, the splice) are :mod:`retouch_console.backend.edits.segment`'s; the
store splices the take into its parent when it is finished (``RecordingStore.splice_take``).

Stop during a segment edit (the console says which of these happens):

- before the segment starts (pre-roll, α still 0): the edit is **discarded**; nothing is saved;
- inside the segment: α **falls** to 0 over the blend time from now, the post-roll plays, and
  what was done is spliced (the segment then ends where α reached 0);
- in the post-roll (α is 0 already): the post-roll plays to its end and the edit is spliced;
- a second Stop, and a safe stop at any point, discard the edit: never a truncated take.

Camera frames: the splice fades the joint data from the parent into the edit over the pre-roll
and back over the post-roll; a simulated camera's frame of such an instant is drawn from the
pose the splice gives that instant (:meth:`SegmentRun.frame_qpos`), so the child's frames and
joints agree everywhere, not only inside the segment.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from retouch_console.backend.edits.segment import Segment, lead_in_positions, raised_cosine
from retouch_console.backend.edits.time_warp import uniform_positions, warp
from retouch_console.backend.plants.recorded import RecordedLeader, Track

#: What a Stop does, by where the edit is.
DISCARD, FALL, FINISH = "discard", "fall", "finish"


class SegmentRun:
    """One segment edit of ``track`` (a recording's checked command rows) by ``segment``, at
    ``period`` [s]."""

    def __init__(self, track: Track, segment: Segment, period: float, lead_in: bool = False) -> None:
        self.segment = segment
        self.period = float(period)
        segment.check_within(track.duration)
        n = track.n_samples
        self.i0, self.i1 = segment.window_rows(n, self.period)
        if lead_in:  # from the recording's start at its own speed, slowing into the window
            positions, factor = lead_in_positions(segment, n, self.period)
        else:
            positions = self.i0 + uniform_positions(self.i1 - self.i0, segment.edit_speed)
            factor = np.full(len(positions), segment.edit_speed)
        # the parent's follower, which the splice fades from and back to (frame_qpos); a track the
        # console shares with the loop carries the command only: the angle the follower tracked
        # (within its tracking error) stands in for it
        self.parent_angle = track.angle if track.follower is None else track.follower
        self.parent_duration = track.duration
        self.positions = positions  # the parent row of every leader row (fractional)
        self.leader = RecordedLeader(
            warp(track.angle, positions, None),
            warp(track.velocity, positions, factor),
            warp(track.torque, positions, None),
            self.period,
        )
        self.lead_in = lead_in
        self.fall_from: float | None = None  # parent time where a Stop made α fall
        self.finish_at: float | None = None  # parent time where the edit ends after a Stop
        self.stops = 0

    def parent_time(self, index: int | None = None) -> float:
        """The parent time [s] of the leader's row ``index`` (default: the current one)."""
        i = self.leader.index if index is None else index
        return float(self.positions[min(i, len(self.positions) - 1)]) * self.period

    def alpha(self, level: float) -> float:
        """This tick's α: the schedule's shape at the current parent time × ``level`` (the α the
        operator chose, live), × the fall after a Stop."""
        t = self.parent_time()
        shape = float(self.segment.alpha_shape(np.array([t]))[0])
        if self.fall_from is not None:
            ramp = self.segment.ramp or self.period
            shape *= 1.0 - float(raised_cosine(np.array([(t - self.fall_from) / ramp]))[0])
        return min(1.0, max(0.0, level * shape))

    def request_stop(self) -> str:
        """What a Stop does now (:data:`DISCARD`, :data:`FALL` or :data:`FINISH`), remembered."""
        self.stops += 1
        t, seg = self.parent_time(), self.segment
        if self.stops > 1 or t < seg.start:
            return DISCARD
        if t >= seg.end or self.fall_from is not None:
            return FINISH
        self.fall_from = t
        self.finish_at = t + (seg.ramp or self.period) + seg.post
        return FALL

    @property
    def done(self) -> bool:
        """True once the window (or, after a Stop, the fall and the post-roll) has been played."""
        if self.leader.finished:
            return True
        return self.finish_at is not None and self.parent_time() >= self.finish_at - 1e-9

    def splice_weight(self, t: float) -> float:
        """β at parent time ``t`` [s] as the splice will weigh the edit there: the segment's,
        with its end moved to where α fell to 0 after a Stop inside it (as the splice moves it)."""
        seg = self.segment
        if self.finish_at is not None and self.finish_at - seg.post < seg.end:
            end = max(self.finish_at - seg.post, seg.start + 1e-9)
            seg = Segment(seg.start, end, seg.edit_speed, seg.blend, seg.pre_roll, seg.post_roll, seg.alpha)
        return float(seg.splice_weight(np.array([t]), self.parent_duration)[0])

    def frame_qpos(self, take_time: float, qpos: np.ndarray, arm) -> np.ndarray:
        """The scene to draw the frame of take time ``take_time`` [s] from: ``qpos`` (the
        follower's scene now) with the follower arm ``arm``'s joints where the splice puts that
        instant, parent + β·(now − parent) at its parent time, so the frame shows the pose the
        child's joint data holds (the segment itself, β = 1, is ``qpos`` as it is). The rest of
        the scene (a tube) is the edit's own: the recording holds no other pose."""
        if self.parent_angle is None or len(self.parent_angle) == 0:
            return qpos
        row = min(max(int(round(take_time / self.period)), 0), len(self.positions) - 1)
        position = float(self.positions[row])
        beta = self.splice_weight(position * self.period)
        if beta >= 1.0:
            return qpos
        lo = min(int(np.floor(position)), len(self.parent_angle) - 1)
        hi = min(lo + 1, len(self.parent_angle) - 1)
        frac = position - lo
        parent = self.parent_angle[lo] + frac * (self.parent_angle[hi] - self.parent_angle[lo])
        out = np.array(qpos, dtype=float, copy=True)
        now = out[arm.qpos_adr]
        out[arm.qpos_adr] = parent + beta * (now - parent)
        for joint in arm.config.all_joints:  # mimic joints (a finger) follow their source
            if joint.mimic is not None:
                target = arm.model.joint(arm.prefix + joint.name).qposadr[0]
                source = arm.model.joint(arm.prefix + joint.mimic.joint).qposadr[0]
                out[target] = joint.mimic.multiplier * out[source] + joint.mimic.offset
        return out

    def describe(self) -> str:
        s = self.segment
        w0, w1 = self.i0 * self.period, (self.i1 - 1) * self.period
        lead = ", from the start at ×1 (lead-in)" if self.lead_in else ""
        return (
            f"segment {s.start:g}-{s.end:g} s at ×{s.edit_speed:g} (window {w0:.2f}-{w1:.2f} s{lead}, "
            f"blend {s.ramp:g} s): {self.leader.duration:.2f} s to play"
        )


class EditorKeeper:
    """Holds a simulated editor with its virtual hand along the recorded motion, while α = 1
    leaves the follower-editor pair without an anchor and nobody holds the editor.

    Each tick the hand's target is the recorded leader's hand pose (forward kinematics of the
    current row on a private copy of the arm's model), so the pair follows the recording unless
    someone pushes it. It yields at once when anyone else sets the hand's target.
    """

    def __init__(self, arm, hand) -> None:
        self.arm, self.hand = arm, hand
        self.data = mujoco.MjData(arm.model)
        self.target = None
        gains = hand.gains
        self.open, self.closed = gains.gripper_open, gains.gripper_closed

    @property
    def free(self) -> bool:
        """True when nobody holds the editor (no target, no script) or the keeper holds it."""
        hand = self.hand
        return hand.script is None and (hand.target is None or hand.target is self.target)

    def keep(self, angle: np.ndarray) -> None:
        """Target the hand pose of the recorded ``angle`` [rad] (n_joints,)."""
        d, arm = self.data, self.arm
        d.qpos[arm.qpos_adr] = angle
        mujoco.mj_kinematics(arm.model, d)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[arm.hand_site])
        span = self.closed - self.open
        grip = float(np.clip((angle[-1] - self.open) / span, 0.0, 1.0)) if span else None
        self.hand.set_target(d.site_xpos[arm.hand_site].copy(), quat, grip)
        self.target = self.hand.target

    def let_go(self) -> None:
        if self.target is not None and self.hand.target is self.target:
            self.hand.release()
        self.target = None


def keeps_editor(alpha: float) -> bool:
    """α at which the pair has no anchor to the recording (the follower law's (1−α) is 0)."""
    return math.isclose(alpha, 1.0, abs_tol=1e-9)
