"""Gated track initiation: M-of-N confirmation before a track (re)starts, and a clutter map.

:class:`GatedInitiation` is an :class:`standoff_mj.interfaces.Estimator` around a
:class:`standoff_mj.estimation.ekf.TargetEKF`. While the EKF tracks or coasts, every detection
goes to it unchanged (its own chi-square gate). While it has no track ("searching": the cue;
"lost": its prediction), a detection no longer initialises it on sight; it is a *candidate*:

1. Back-projected onto the target's plane (2-D: the centre plane; 3-D: along the ray at the
   range of the box size), horizontal position ``z`` [m, world ENU].
2. Gated against where the target can be: within ``sqrt(chi2(gate_probability, 2) (sigma^2
   + s_m^2)) + max_speed_m_s * dt`` of the reference, capped at ``max_gate_m`` (a long loss
   must not open the gate to the whole map). The reference is the cue (position, its
   1-sigma ``sigma``, dt since the start) while searching, and the last accepted estimate
   (dt since then) once lost: a target that stopped or turned under cover is still inside
   this reach set, where the EKF's constant-velocity prediction has driven on without it.
   In a fleet (``fleet``: the shared, fused estimate) a candidate must also lie inside the
   chi-square gate of that estimate's prediction while it is tracking: another vehicle
   sees the car now, so a car elsewhere is not it, whatever this vehicle's own lost track
   (which may have drifted off the road) still admits (coop-street-real, seed 2: a parked
   look-alike 40 m off the road confirmed from a drifted track while two vehicles tracked
   the car).
3. Refused if within ``clutter_radius_m`` of the clutter map: detections the tracking EKF
   rejected farther than ``clutter_radius_m`` from its estimate (a look-alike the gate kept
   out), remembered for ``clutter_memory_s`` after they were last seen (a parked look-alike
   stays known; a moving one's old positions expire).
4. Confirmed when ``confirm_m`` of the last ``confirm_n`` camera frames hold gated candidates
   of the newest one's chain (one object's history: each candidate joins the chain whose
   straight-line fit predicts it best, :meth:`GatedInitiation._best_chain`) consistent with
   it (each within ``consistency_m + max_speed_m_s * dt``: a look-alike faster than the
   target never is). Once lost, a confirmed candidate outside the
   gate of the EKF's prediction (1-sigma capped at ``predict_std_m``) must also have moved
   at ``min_speed_m_s`` to ``max_speed_m_s`` over ``motion_window_s``: a parked look-alike
   inside the reach set is not the target that drove under cover (it goes on the clutter
   map); a target that parks in the open beyond the prediction is reacquired when it moves
   again. A chain already seen driving like the target (:meth:`GatedInitiation._moving`:
   its fit resolves the speed range and puts it inside, one unbroken sighting) need not
   span the window: between buildings a car is in view for a few seconds only. Inside the
   prediction gate the M-of-N consistency is the only speed check.
   While searching, a candidate beyond the cue's own gate (reached only as the gate grows at
   ``max_speed_m_s``) must likewise be a chain spanning the window whose position and
   velocity continue the cue (at rest +- ``ekf.init_velocity_std``): the continuity test.
   The newest detection then initialises the EKF (``TargetEKF.initialise``) with the
   chain's measured velocity (its straight-line fit fused with the 0 +- init_velocity_std
   prior), not at rest.

Counts: ``n_confirmed`` (initialisations), ``n_gate_rejected`` (candidates outside the gate),
``n_clutter_rejected`` (candidates on the clutter map), ``n_tentative`` (gated candidates
awaiting confirmation); logged as the columns ``init_confirmed``, ``init_rejected`` (gate +
clutter) and ``init_tentative`` (cumulative counts).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace

import numpy as np

from standoff_mj.estimation.ekf import TargetEKF, chi2_ppf
from standoff_mj.estimation.initiation_params import InitiationParams  # noqa: F401  (re-exported)
from standoff_mj.sensing.camera import back_project_to_plane
from standoff_mj.signals import Detection, TargetEstimate, TrackStatus
from standoff_mj.world.roads import nearest_road, road_distance

__all__ = ["InitiationParams", "GatedInitiation"]

_NO_TRACK = (TrackStatus.SEARCHING, TrackStatus.LOST)


class GatedInitiation:
    """The Estimator contract around a :class:`TargetEKF` (see the module docstring).

    ekf: the filter (its intrinsics, centre height, cue and parameters are read, never
    changed). params: :class:`InitiationParams`.
    """

    rate_hz = None  # on the sensor's frames, as the EKF
    log_columns = {"init_confirmed": (), "init_rejected": (), "init_tentative": (),
                   "assoc_others": (), "assoc_claimed": (), "assoc_switched": ()}  # fmt: skip

    def __init__(self, ekf: TargetEKF, params: InitiationParams) -> None:
        self.ekf = ekf
        self.params = params
        # A fleet's shared estimate (``estimate()`` -> TargetEstimate, e.g. CI fusion), set
        # by the composition root: while it is tracking, a candidate must also fall inside
        # its gate (:meth:`_in_fleet_gate`). None: alone.
        self.fleet = None
        # The world's road centrelines (x0, y0, x1, y1) [m], set by the composition root for
        # ``road_gate_m`` (:mod:`standoff_mj.world.roads`); empty: no road gate.
        self.roads: tuple = ()
        self._gate = chi2_ppf(params.gate_probability, 2)
        self._gate4 = chi2_ppf(params.gate_probability, 4)  # position + velocity
        self._plane_z = ekf.cue_position_w[2] + ekf.target_center_height_m
        self.reset()

    # ---------------------------------------------------------------- contract
    def reset(self) -> None:
        """Forget the track, the candidates, the clutter map and the counts."""
        self.ekf.reset()
        self._frame = 0
        self._t_frame: float | None = None
        self._t0: float | None = None
        self._cands: deque = deque()  # (frame, t, x, y) of gated candidates
        self._clutter: list[list[float]] = []  # [x, y, t_last_seen]
        self._last_fix: tuple[float, float, float, float] | None = None
        self._fix_state: tuple[np.ndarray, np.ndarray, float] | None = None
        self.n_confirmed = 0
        self.n_gate_rejected = 0
        self.n_clutter_rejected = 0
        self.n_tentative = 0
        self._chain = 0  # id of the newest tentative chain
        self._others: list[_OtherTrack] = []  # cars seen beside the target
        self.associated: Detection | None = None  # the detection fed (or offered) last
        self.n_claimed = 0  # candidates explained by another car's track
        self.n_switched = 0  # frames where a candidate other than the aim's was fed
        self.n_multi = 0  # frames with more than one candidate

    def predict(self, t: float) -> None:
        """The EKF's predict; counts camera frames (one predict per frame)."""
        if self._t0 is None:
            self._t0 = t
        if self._t_frame is None or t > self._t_frame:
            self._t_frame = t
            self._frame += 1
        self.ekf.predict(t)

    def estimate(self) -> TargetEstimate:
        """The EKF's estimate."""
        return self.ekf.estimate()

    def update(self, detection: Detection) -> bool:
        """Fuse (tracking) or confirm (no track) one detection; True if the EKF took it.

        A detection with ``others`` (several car-like blobs in the frame) goes through
        :meth:`_associate` first; ``associated`` is then the detection fed or offered."""
        self.associated = detection
        if detection.others or self._others:
            return self._associate(detection)
        ekf = self.ekf
        if ekf.status not in _NO_TRACK:
            ok = ekf.update(detection)
            if ok:
                self._fix()
            elif self.params.clutter_radius_m > 0.0:
                self._note_clutter(detection)
            return ok
        # One object's chain even with one candidate per frame: a look-alike passing where
        # the target was last seen must not inherit the target's history (M-of-N, span).
        return self._initiate(detection, chains=True)

    def _initiate(self, detection: Detection, chains: bool = False) -> bool:
        """The no-track path for one candidate (gate, clutter map, M-of-N, motion test).

        chains: count and test only the candidate's own tentative chain (a chain is one
        object's consistent history, so two blobs alternating, or a car passing where
        another was seen a moment ago, are never taken for one moving car); false: every
        consistent earlier candidate counts (kept for tests of the earlier rule)."""
        ekf = self.ekf
        z = self._ground(detection)
        if z is None:
            self.n_gate_rejected += 1
            return False
        t = detection.t_capture
        if not self._in_gate(z, t) or not self._in_fleet_gate(z, t):
            self.n_gate_rejected += 1
            return False
        if not self._on_track_road(z):
            self.n_gate_rejected += 1
            return False
        if self._on_clutter(z, t):
            self.n_clutter_rejected += 1
            return False
        p = self.params
        frame = self._frame
        cands = self._cands
        keep_s = 2.0 * p.motion_window_s  # long enough to span the window
        while cands and cands[0][0] <= frame - p.confirm_n and t - cands[0][1] > keep_s:
            cands.popleft()
        consistent = [
            c
            for c in cands
            if math.hypot(z[0] - c[2], z[1] - c[3])
            <= p.consistency_m + p.max_speed_m_s * max(t - c[1], 0.0)
        ]
        if chains:
            # Join the chain that best predicts the candidate (a new chain if none does);
            # M-of-N counts that chain's frames only.
            prev = [c for c in consistent if c[0] < frame]
            chain = self._best_chain({c[4] for c in cands if c[0] < frame}, z, t, frame)
            if chain is None:
                self._chain += 1
                chain = self._chain
            consistent = [c for c in prev if c[4] == chain]
            recent = len({c[0] for c in consistent if c[0] > frame - p.confirm_n})
        else:
            chain = 0
            recent = sum(1 for c in consistent if c[0] > frame - p.confirm_n)
        cands.append((frame, t, z[0], z[1], chain))
        self.n_tentative += 1
        if recent + 1 < p.confirm_m:
            return False
        # A lost target seen driving: its chain's fitted speed is above min_speed by more
        # than the gate's sigmas of the fit. It may be confirmed before the chain spans the
        # motion window (between buildings a car is in view for 2-5 s, and the scan finds
        # it some way into that: lost-and-found on the model detector lost 8 of 20 seeds
        # to chains of 2.0-2.6 s, docs/vision.md).
        moving = ekf.status == TrackStatus.LOST and self._moving(consistent, z, t)
        if ekf.status == TrackStatus.LOST and not self._near_prediction(z, t):
            # Far from where the lost track should be, but within its reach: only a
            # candidate that moves is taken for the target; one that stands still for the
            # motion window is a parked look-alike (clutter).
            old = consistent[0]
            span = t - old[1]
            if span < p.motion_window_s and not moving:
                return False
            moved = math.hypot(z[0] - old[2], z[1] - old[3])
            if moved < p.min_speed_m_s * span:
                self._add_clutter(z, t)
                self.n_clutter_rejected += 1
                cands.clear()
                return False
            if moved > p.max_speed_m_s * span:
                return False  # faster than the target: a passing look-alike
        far_cue = ekf.status == TrackStatus.SEARCHING and not self._near_cue(z)
        if p.continuity_test and (ekf.status == TrackStatus.LOST or far_cue):
            # Lost: the chain must continue the last fix. Searching, beyond the cue's own gate
            # (reached only through the max_speed growth of the reach set, e.g. a look-alike
            # on a parallel road while the target is hidden): it must continue the cue.
            fix = self._cue_state() if far_cue else self._fix_state
            verdict = self._continues_last_fix(consistent, z, t, fix, wait=not moving)
            if verdict is not True:
                if verdict is not None:
                    # A moving car that is not the lost target: from now on it is another
                    # car's track (it claims its candidates; the camera stops following it).
                    self._others.append(verdict)
                    self.n_clutter_rejected += 1
                    cands.clear()
                return False
        if not ekf.initialise(detection, *self._chain_velocity(consistent, z, t)):
            return False
        self.n_confirmed += 1
        self._fix()
        cands.clear()
        return True

    def log_row(self, t: float) -> tuple[float, ...]:
        """Cumulative counts: confirmations, rejections (gate + clutter), tentatives; the
        number of other cars' tracks now, candidates they claimed, association switches."""
        return (
            float(self.n_confirmed),
            float(self.n_gate_rejected + self.n_clutter_rejected),
            float(self.n_tentative),
            float(len(self._others)),
            float(self.n_claimed),
            float(self.n_switched),
        )

    # ---------------------------------------------------------------- association
    def _associate(self, detection: Detection) -> bool:
        """Global-nearest-neighbour association of a frame's candidates (``detection`` and
        its ``others``) to the target track and the other cars' tracks.

        Each candidate's ground position ``g`` (covariance ``R_g`` from the EKF's pixel and
        size noise through the back-projection) is compared with each track's predicted
        ground position (covariance ``P``): ``d2 = y^T (P + R_g)^-1 y`` and the cost
        ``d2 + ln det(P + R_g)`` (the negative log-likelihood). A candidate inside an other
        car's chi-square gate and costlier for the target is that car's (claimed); of the
        rest, the target's cheapest goes to the EKF (whose own NIS gate still decides).
        Candidates left over in a frame where the target was accepted are other cars:
        they update their track or start one. With no target track, the unclaimed
        candidates go through the initiation, each on its own chain."""
        ekf = self.ekf
        t = detection.t_capture
        cands = (detection, *detection.others)
        if len(cands) > 1:
            self.n_multi += 1
        others = self._others
        for o in others:
            o.predict(t)
        meas = []
        for c in cands:
            g = self._ground(c)
            meas.append(None if g is None else (np.array(g), self._ground_cov(c, g)))
        tracking = ekf.status not in _NO_TRACK
        tgt = self._target_ground(t) if tracking else None
        gate = self._gate
        claimed: dict[int, int] = {}  # candidate -> other track
        cost_t: dict[int, float] = {}
        for i, m in enumerate(meas):
            if m is None:
                continue
            g, Rg = m
            ct = math.inf
            if tgt is not None:
                d2, ct = _cost(g - tgt[0], tgt[1] + Rg)
                cost_t[i] = ct
            best = (math.inf, -1)
            for j, o in enumerate(others):
                d2, co = _cost(g - o.x[:2], o.P[:2, :2] + Rg)
                if d2 <= gate and co < best[0]:
                    best = (co, j)
            if best[1] >= 0 and best[0] < ct:
                claimed[i] = best[1]
        if tracking:
            free = [i for i in cost_t if i not in claimed]
            ok = False
            fed = None
            if free:
                fed = min(free, key=lambda i: cost_t[i])
                self.associated = cands[fed]
                if fed != 0:
                    self.n_switched += 1
                ok = ekf.update(cands[fed])
                if ok:
                    self._fix()
                elif self.params.clutter_radius_m > 0.0:
                    self._note_clutter(cands[fed])
            elif claimed:
                self.associated = cands[min(claimed)]
            # The other cars: each track takes its claimed candidate; in a frame where the
            # target was accepted every other candidate is another car.
            for i, m in enumerate(meas):
                if m is None or i == fed and ok:
                    continue
                if i in claimed:
                    others[claimed[i]].update(m[0], m[1])
                    self.n_claimed += 1
                elif ok and _cost(m[0] - tgt[0], tgt[1] + m[1])[0] > gate:
                    # Outside the target's gate (not a second blob of the target itself).
                    others.append(_OtherTrack(m[0], m[1], t, ekf.params))
        else:
            ok = False
            for i, m in enumerate(meas):
                if i in claimed:
                    others[claimed[i]].update(m[0], m[1])
                    self.n_claimed += 1
                    self.n_clutter_rejected += 1
            for i, c in enumerate(cands):
                if i in claimed or meas[i] is None:
                    continue
                if self._initiate(c, chains=True):
                    self.associated = c
                    ok = True
                    break
        cap = self.params.predict_std_m
        self._others = [o for o in others if o.std_m() <= cap]
        return ok

    def _target_ground(self, t: float):
        """The target track's predicted ground position at ``t`` [m] and its (2, 2)
        covariance [m^2] (horizontal)."""
        e = self.ekf.estimate()
        h = t - e.t
        p = np.array(e.position_w[:2]) + np.array(e.velocity_w[:2]) * h
        d = self.ekf.params.dim
        P = np.asarray(e.covariance)
        F = np.zeros((2, 2 * d))
        F[0, 0] = F[1, 1] = 1.0
        F[0, d] = F[1, d + 1] = h
        return p, F @ P @ F.T

    def _ground_cov(self, det: Detection, g) -> np.ndarray:
        """(2, 2) covariance [m^2] of the candidate's ground position: the EKF's pixel noise
        (u, v; plus the pointing variance) and size noise through the back-projection
        (central differences of :meth:`_ground`, 0.1 px steps)."""
        prm = self.ekf.params
        f = self.ekf.intrinsics.f_px
        su2 = prm.pixel_noise_px**2 + f * f * det.pointing_var_rad2
        var = (su2, su2, prm.size_noise_px**2)
        h = 0.1
        R = np.zeros((2, 2))
        for k, name in enumerate(("u_px", "v_px", "size_px")):
            a = self._ground(replace(det, **{name: getattr(det, name) + h}, others=()))
            b = self._ground(replace(det, **{name: getattr(det, name) - h}, others=()))
            if a is None or b is None:
                continue
            col = (np.array(a) - np.array(b)) / (2.0 * h)
            R += var[k] * np.outer(col, col)
        # A floor of 1 cm: the 2-D model has no size term, so R is singular along a ray
        # only for a ray in the plane (never for a camera above it); this keeps det > 0.
        return R + np.eye(2) * 1e-4

    # ---------------------------------------------------------------- accessors
    @property
    def status(self) -> TrackStatus:
        """The EKF's track status."""
        return self.ekf.status

    @property
    def tentative(self) -> tuple[float, float] | None:
        """Newest gated candidate awaiting confirmation [m, world ENU, horizontal], or None
        (no track candidate seen in the last ``confirm_n`` camera frames)."""
        if self.ekf.status not in _NO_TRACK or not self._cands:
            return None
        c = self._cands[-1]
        if c[0] <= self._frame - self.params.confirm_n:
            # Not seen for confirm_n frames: it can no longer be confirmed (M-of-N), so it
            # awaits nothing. Kept, the search camera would stare at the empty spot where a
            # passing look-alike was last seen and never scan again.
            return None
        return (c[2], c[3])

    @property
    def clutter_points(self) -> list[tuple[float, float]]:
        """The clutter map's points [m, world ENU, horizontal]."""
        return [(c[0], c[1]) for c in self._clutter]

    # ---------------------------------------------------------------- internals
    def _fix(self) -> None:
        # The last accepted state: where a lost target was last known to be.
        e = self.ekf.estimate()
        self._last_fix = (e.position_w[0], e.position_w[1], max(e.std[0], e.std[1]), e.t)
        # Its horizontal state [x, y, vx, vy] and covariance, for the continuity test.
        d = self.ekf.params.dim
        idx = [0, 1, d, d + 1]
        P = np.asarray(e.covariance)[np.ix_(idx, idx)]
        xs = np.array([e.position_w[0], e.position_w[1], e.velocity_w[0], e.velocity_w[1]])
        self._fix_state = (xs, P, e.t)

    def _ground(self, det: Detection) -> tuple[float, float] | None:
        """Horizontal position [m] of the detection's target (None if the ray misses)."""
        ekf = self.ekf
        intr = ekf.intrinsics
        if ekf.params.dim == 2:
            g = back_project_to_plane(det, intr, self._plane_z)
            return None if g is None else (g[0], g[1])
        if det.size_px <= 0.0:
            return None
        d = intr.ray_w(det.u_px, det.v_px, det.R_wc)
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        rho = 2.0 * intr.f_px * ekf.target_radius_m / det.size_px
        c = det.cam_pos_w
        return (c[0] + rho * d[0] / n, c[1] + rho * d[1] / n)

    def _in_gate(self, z: tuple[float, float], t: float) -> bool:
        if self.ekf.status == TrackStatus.SEARCHING:
            e = self.ekf.estimate()
            t_ref = self._t0 if self._t0 is not None else t
            ref = (e.position_w[0], e.position_w[1], max(e.std[0], e.std[1]), t_ref)
        else:
            ref = self._last_fix
        if ref is None:
            return False
        x, y, sigma, t_ref = ref
        p = self.params
        reach = math.sqrt(self._gate * (sigma * sigma + p.consistency_m**2))
        reach += p.max_speed_m_s * max(t - t_ref, 0.0)
        return math.hypot(z[0] - x, z[1] - y) <= min(reach, p.max_gate_m)

    def _in_fleet_gate(self, z: tuple[float, float], t: float) -> bool:
        """Inside the chi-square gate (``gate_probability``, 2 dof) of the fleet's shared
        estimate predicted to ``t`` (its horizontal covariance plus ``consistency_m^2``),
        while that estimate is tracking: another vehicle sees the car now, so a candidate
        elsewhere is not it, however well it fits this vehicle's own (lost, perhaps wrong)
        reach set. True without a fleet (``fleet`` None) or when the fleet has no track."""
        fleet = self.fleet
        if fleet is None:
            return True
        e = fleet.estimate()
        if e is None or e.status != TrackStatus.TRACKING:
            return True
        h = t - e.t
        dx = z[0] - (e.position_w[0] + e.velocity_w[0] * h)
        dy = z[1] - (e.position_w[1] + e.velocity_w[1] * h)
        c = e.covariance
        r2 = self.params.consistency_m**2
        d = self.ekf.params.dim
        # Position and velocity blocks of the fused covariance, predicted over h.
        pxx = float(c[0, 0] + 2 * h * c[0, d] + h * h * c[d, d]) + r2
        pyy = float(c[1, 1] + 2 * h * c[1, d + 1] + h * h * c[d + 1, d + 1]) + r2
        pxy = float(c[0, 1] + h * (c[0, d + 1] + c[1, d]) + h * h * c[d, d + 1])
        if pxx * pyy - pxy * pxy <= 0.0:
            return True
        d2, _ = _cost(np.array([dx, dy]), np.array([[pxx, pxy], [pxy, pyy]]))
        return d2 <= self._gate

    def _on_track_road(self, z: tuple[float, float]) -> bool:
        """Within ``road_gate_m`` of the road the track was on: the road nearest the last
        fix (lost) or the cue (searching); True without roads or with the gate off. A car
        keeps to its road; a look-alike parked off it or on another road is not the
        target, however near the reach set puts it."""
        r = self.params.road_gate_m
        if r <= 0.0 or not self.roads:
            return True
        f = self._last_fix
        ref = (f[0], f[1]) if f is not None else self.ekf.cue_position_w[:2]
        road = nearest_road(self.roads, ref)
        return not road or road_distance(road[0], z) <= r

    def _near_cue(self, z: tuple[float, float]) -> bool:
        """Inside the cue's gate without its growth: ``sqrt(chi2(gate_probability, 2)
        (sigma_cue^2 + s_m^2))`` of the cue position (while searching)."""
        e = self.ekf.estimate()
        sigma = max(e.std[0], e.std[1])
        r = math.sqrt(self._gate * (sigma * sigma + self.params.consistency_m**2))
        return math.hypot(z[0] - e.position_w[0], z[1] - e.position_w[1]) <= r

    def _cue_state(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The hand-off cue as a fix for the continuity test: its position and 1-sigma, at
        rest +- ``ekf.init_velocity_std`` (the EKF's own initial velocity prior), at the
        first frame's time; horizontal [x, y, vx, vy] and its covariance."""
        e = self.ekf.estimate()
        sp = max(e.std[0], e.std[1]) ** 2
        sv = self.ekf.params.init_velocity_std**2
        xs = np.array([e.position_w[0], e.position_w[1], 0.0, 0.0])
        t0 = self._t0 if self._t0 is not None else e.t
        return xs, np.diag([sp, sp, sv, sv]), t0

    def _moving(self, chain, z: tuple[float, float], t: float) -> bool:
        """Does the candidate's chain (``chain`` + ``z`` at ``t``, this frame's) drive like
        the target? Its straight-line fit's speed exceeds ``min_speed_m_s`` by more than
        sqrt(gate) (the 2-dof gate's sigmas) of the fit's velocity 1-sigma, ``consistency_m
        / sqrt(sum (t - t_mean)^2)`` per axis, is at most ``max_speed_m_s``, and the fit is
        fine enough to tell those apart; the chain
        is one unbroken sighting (no run of missed frames longer than M-of-N allows,
        ``confirm_n - confirm_m``): across a gap a chain
        may hold two cars (one hidden, another come into view where it was), which the
        motion window, not this shortcut, must sort out."""
        p = self.params
        frames = [c[0] for c in chain] + [self._frame]
        if any(
            b - a > p.confirm_n - p.confirm_m + 1 for a, b in zip(frames, frames[1:], strict=False)
        ):
            return False
        pts = [(c[1], c[2], c[3]) for c in chain] + [(t, z[0], z[1])]
        if len(pts) < 3:
            return False
        _, stt, _, _, vx, vy = _line_fit(pts)
        if stt <= 0.0:
            return False
        sigma_v = p.consistency_m / math.sqrt(stt)
        speed = math.hypot(vx, vy)
        k = math.sqrt(self._gate) * sigma_v
        # The fit must resolve the target's speed range (min_speed to max_speed) at the
        # gate's confidence, 2 k < max - min (~1.5 s of frames here): a shorter chain's
        # continuity test is too weak to tell the target from a look-alike (coop-street-real
        # seed 2: a 1.0 s chain at 5.8 m/s, 29 m off the truth, was confirmed). Then it must
        # drive (above min_speed by k) no faster than the fastest plausible target (a passing
        # look-alike: inside the prediction gate nothing else checks its speed).
        if 2.0 * k >= p.max_speed_m_s - p.min_speed_m_s:
            return False
        return p.min_speed_m_s + k < speed <= p.max_speed_m_s

    def _continues_last_fix(self, chain, z: tuple[float, float], t: float, fix=None,
                            wait: bool = True):  # fmt: skip
        """Is the candidate's chain the lost target, driven on under the EKF's own motion
        model since its last fix? The chain (``chain`` + ``z``, spanning at least
        ``motion_window_s``) is fitted with a straight line (least squares, each point
        1-sigma ``consistency_m`` per axis): its horizontal state now, position and
        velocity, with the fit's covariance. The last fix's horizontal state (the EKF's
        posterior position, velocity and their covariance when it last took a detection)
        is predicted over the T since then with the EKF's constant-velocity model and
        white-noise acceleration q = ``ekf.accel_intensity`` (covariance ``F P F^T +
        Q(T)``, ``Q`` = q [[T^3/3, T^2/2], [T^2/2, T]] per axis). The two states are
        chi-square gated together (4 dof, ``gate_probability``).

        Position and velocity together: q bounds how far the velocity can have changed
        (q T) and how the position then moves with it (q T^2 / 2), so a target that
        stopped, turned or drove on under cover passes, while a car that is merely within
        reach of the fix, seen driving a path the target could not have joined (a
        look-alike on the parallel road after a long loss: a position-only test, whose
        ``q T^3 / 3`` grows as T^3, lets it in), is refused. The chain's velocity is
        measured; the lost track's velocity enters with its own covariance (a track
        re-initialised just before the loss has a wide one and constrains little).

        ``fix``: ``(state [x, y, vx, vy], its (4, 4) covariance, time)``, the last fix's
        (:meth:`_fix`) or, while searching, the cue's (:meth:`_cue_state`); None: True.

        ``wait``: a chain shorter than the window waits (None); false for a chain already
        seen driving (:meth:`_moving`), whose fit's covariance carries its shortness.

        Returns True (it continues), None (the chain is shorter than the window: wait) or,
        refused, an :class:`_OtherTrack` of the chain's fit (another car)."""
        p = self.params
        pts = [(c[1], c[2], c[3]) for c in chain] + [(t, z[0], z[1])]
        if wait and t - pts[0][0] < p.motion_window_s:
            return None  # not yet: wait for a chain long enough to measure a velocity
        if fix is None:
            return True
        n = len(pts)
        tm, stt, xm, ym, vx, vy = _line_fit(pts)
        r2 = p.consistency_m**2
        h = t - tm
        # The chain's state [x, y, vx, vy] at t and its covariance (the line fit's).
        xc = np.array([xm + vx * h, ym + vy * h, vx, vy])
        Pc = np.zeros((4, 4))
        Pc[0, 0] = Pc[1, 1] = r2 * (1.0 / n + h * h / stt)
        Pc[2, 2] = Pc[3, 3] = r2 / stt
        Pc[0, 2] = Pc[2, 0] = Pc[1, 3] = Pc[3, 1] = r2 * h / stt
        xf, Pf, tf = fix
        T = max(t - tf, 0.0)
        F = np.eye(4)
        F[0, 2] = F[1, 3] = T
        q = self.ekf.params.accel_intensity
        Q = np.zeros((4, 4))
        Q[0, 0] = Q[1, 1] = q * T**3 / 3.0
        Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * T * T / 2.0
        Q[2, 2] = Q[3, 3] = q * T
        y = xc - F @ xf
        S = F @ Pf @ F.T + Q + Pc
        if float(y @ np.linalg.solve(S, y)) <= self._gate4:
            return True
        prm = self.ekf.params
        o = _OtherTrack(xc[:2], np.eye(2) * r2, t, prm)
        o.x[2:] = (vx, vy)
        o.P[2, 2] = o.P[3, 3] = r2 / stt
        return o

    def _best_chain(self, ids, z: tuple[float, float], t: float, frame: int) -> int | None:
        """The tentative chain (of ``ids``) that best predicts candidate ``z`` at ``t``, or
        None if none gates it.

        A chain seen at two or more times predicts with its straight-line fit (each point
        1-sigma ``consistency_m`` per axis): ``d2 = |z - fit(t)|^2 / var``, var = s_m^2 (1 +
        1/n + (t - t_mean)^2 / sum (t_i - t_mean)^2) + q dt^3 / 3 (dt since its newest
        point, q = ``ekf.accel_intensity``); a one-time chain by its point with the reach
        ``consistency_m + max_speed_m_s dt`` as the gate radius. Smallest d2 within the
        chi-square gate wins. Why not the newest candidate within reach, as before: after a
        short gap a look-alike passing the spot where the target was seen a second ago is
        within that reach of the target's chain, and joined it (their mixed history then
        spans the motion window and its line meets the last fix); its own chain, moving on
        at its own velocity, predicts it far better."""
        p = self.params
        r2 = p.consistency_m**2
        q = self.ekf.params.accel_intensity
        best, best_d2 = None, math.inf
        for cid in ids:
            pts = [(c[1], c[2], c[3]) for c in self._cands if c[4] == cid and c[0] < frame]
            t_last = max(q_[0] for q_ in pts)
            dt = max(t - t_last, 0.0)
            tm, stt, xm, ym, vx, vy = _line_fit(pts)
            if stt > 0.0:
                h = t - tm
                var = r2 * (1.0 + 1.0 / len(pts) + h * h / stt) + q * dt**3 / 3.0
                dx, dy = z[0] - (xm + vx * h), z[1] - (ym + vy * h)
            else:
                var = (p.consistency_m + p.max_speed_m_s * dt) ** 2 / self._gate
                dx, dy = z[0] - xm, z[1] - ym
            d2 = (dx * dx + dy * dy) / var
            if d2 <= self._gate and d2 < best_d2:
                best, best_d2 = cid, d2
        return best

    def _chain_velocity(self, chain, z: tuple[float, float], t: float):
        """Velocity prior [m/s, world ENU] and its covariance for a track started from a
        confirmed chain (``chain`` + the newest ``z`` at ``t``): the chain's straight-line
        fit (each point 1-sigma ``consistency_m`` per axis: var = s_m^2 / sum (t - t_mean)^2)
        fused with the EKF's 0 +- ``init_velocity_std`` prior. A chain of 3 s at the camera's
        rate measures the velocity to ~0.5 m/s; started at 0 +- 5 m/s instead, a track
        confirmed just before the target drives behind a building coasts at the speed it
        learned in the few frames left and is lost far behind it. Vertical (3-D): the prior."""
        prm = self.ekf.params
        d = prm.dim
        v0 = prm.init_velocity_std**2
        v = np.zeros(d)
        P = np.eye(d) * v0
        pts = [(c[1], c[2], c[3]) for c in chain] + [(t, z[0], z[1])]
        if len(pts) >= 2:
            _, stt, _, _, vx, vy = _line_fit(pts)
            if stt > 0.0:
                vf = self.params.consistency_m**2 / stt
                k = v0 / (v0 + vf)
                v[0], v[1] = k * vx, k * vy
                P[0, 0] = P[1, 1] = k * vf
        return v, P

    def _near_prediction(self, z: tuple[float, float], t: float) -> bool:
        """Inside the chi-square gate of the EKF's prediction (1-sigma capped at
        ``predict_std_m``: a short loss, the target where the CV model says)."""
        e = self.ekf.estimate()
        h = t - e.t
        dx = z[0] - (e.position_w[0] + e.velocity_w[0] * h)
        dy = z[1] - (e.position_w[1] + e.velocity_w[1] * h)
        c = e.covariance
        pxx, pxy, pyy = float(c[0, 0]), float(c[0, 1]), float(c[1, 1])
        top = 0.5 * (pxx + pyy) + math.sqrt(0.25 * (pxx - pyy) ** 2 + pxy * pxy)
        cap = self.params.predict_std_m**2
        if top > cap:
            k = cap / top
            pxx, pxy, pyy = pxx * k, pxy * k, pyy * k
        r2 = self.params.consistency_m**2
        sxx, syy = pxx + r2, pyy + r2
        det = sxx * syy - pxy * pxy
        d2 = (syy * dx * dx - 2.0 * pxy * dx * dy + sxx * dy * dy) / det
        return d2 <= self._gate

    def _add_clutter(self, z: tuple[float, float], t: float) -> None:
        r = self.params.clutter_radius_m
        for c in self._clutter:
            if math.hypot(z[0] - c[0], z[1] - c[1]) <= r:
                c[0], c[1], c[2] = z[0], z[1], t
                return
        self._clutter.append([z[0], z[1], t])

    def _on_clutter(self, z: tuple[float, float], t: float) -> bool:
        p = self.params
        r = p.clutter_radius_m
        if r <= 0.0:
            return False
        keep = [c for c in self._clutter if t - c[2] <= p.clutter_memory_s]
        self._clutter = keep
        for c in keep:
            if math.hypot(z[0] - c[0], z[1] - c[1]) <= r:
                c[2] = t  # seen again: still there (where it was, not where this one is)
                return True
        return False

    def _note_clutter(self, det: Detection) -> None:
        z = self._ground(det)
        if z is None:
            return
        e = self.ekf.estimate()
        r = self.params.clutter_radius_m
        if math.hypot(z[0] - e.position_w[0], z[1] - e.position_w[1]) <= r:
            return  # probably the target with a large innovation, not a look-alike
        self._add_clutter(z, det.t_capture)


def _line_fit(pts) -> tuple[float, float, float, float, float, float]:
    """Least-squares straight line through ``(t, x, y)`` points: (t_mean [s], sum (t -
    t_mean)^2 [s^2], x_mean, y_mean [m], vx, vy [m/s]); velocities 0 if all t are equal."""
    n = len(pts)
    tm = sum(q[0] for q in pts) / n
    stt = sum((q[0] - tm) ** 2 for q in pts)
    xm = sum(q[1] for q in pts) / n
    ym = sum(q[2] for q in pts) / n
    if stt <= 0.0:
        return tm, stt, xm, ym, 0.0, 0.0
    vx = sum((q[0] - tm) * (q[1] - xm) for q in pts) / stt
    vy = sum((q[0] - tm) * (q[2] - ym) for q in pts) / stt
    return tm, stt, xm, ym, vx, vy


def _cost(y: np.ndarray, S: np.ndarray) -> tuple[float, float]:
    """(Mahalanobis d2, GNN cost d2 + ln det S) of the 2-vector ``y`` under ``S``."""
    a, b, c = float(S[0, 0]), float(S[0, 1]), float(S[1, 1])
    det = a * c - b * b
    y0, y1 = float(y[0]), float(y[1])
    d2 = (c * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / det
    return d2, d2 + math.log(det)


class _OtherTrack:
    """A car seen beside the target (a look-alike): constant-velocity Kalman filter on its
    ground position, state [x, y, vx, vy] [m, m/s] world ENU, the target EKF's process
    noise and initial velocity std (``EKFParams``). Its chi-square gate claims candidates
    that are better explained by it than by the target."""

    __slots__ = ("x", "P", "t", "t_seen", "q")

    def __init__(self, g: np.ndarray, Rg: np.ndarray, t: float, prm) -> None:
        self.x = np.array([g[0], g[1], 0.0, 0.0])
        self.P = np.zeros((4, 4))
        self.P[:2, :2] = Rg
        self.P[2, 2] = self.P[3, 3] = prm.init_velocity_std**2
        self.t = self.t_seen = t
        self.q = prm.accel_intensity

    def predict(self, t: float) -> None:
        dt = t - self.t
        if dt <= 0.0:
            return
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.q
        Q = np.zeros((4, 4))
        Q[0, 0] = Q[1, 1] = q * dt**3 / 3.0
        Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt * dt / 2.0
        Q[2, 2] = Q[3, 3] = q * dt
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        self.t = t

    def update(self, g: np.ndarray, Rg: np.ndarray) -> None:
        S = self.P[:2, :2] + Rg
        K = self.P[:, :2] @ np.linalg.inv(S)
        self.x = self.x + K @ (g - self.x[:2])
        IKH = np.eye(4)
        IKH[:, :2] -= K
        self.P = IKH @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        self.t_seen = self.t

    def std_m(self) -> float:
        """Largest horizontal position 1-sigma [m]."""
        a, b, c = self.P[0, 0], self.P[0, 1], self.P[1, 1]
        return math.sqrt(0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b))
