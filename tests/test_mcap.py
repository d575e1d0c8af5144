"""MCAP export (issue #28): ``standoff-mj export RUN_DIR --mcap OUT`` read back with the mcap
reader and the protobuf decoder only, against ``log.npz``: schemas and message counts per
channel, body poses in /tf, LocationFix against enu_to_geodetic, the log columns, the
scene, a fleet's transforms; bad input exits 2 and writes nothing."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from standoff_mj.app import cli
from standoff_mj.frames import quat_array_to_mat, quat_from_yaw_array
from standoff_mj.links import mcap_export
from standoff_mj.links.geodetic import DEFAULT_ORIGIN, GeodeticOrigin, enu_to_geodetic
from standoff_mj.sensing.camera import rotation_pan_tilt
from standoff_mj.sim.log import Log

PRESET = "paper-2d-moving"  # 6-DOF, camera + EKF, one vehicle
FLEET = "coop-2d-moving"  # three vehicles
ORIGIN = GeodeticOrigin(47.3769, 8.5417, 408.0)  # not the default: --origin is used
ROW_TOPICS = ("/tf", "/scene", "/uav0/fix", "/target/fix", "/target/estimate/fix", "/uav0/standoff")


class Read:
    """An exported file decoded: topic -> [(log_time, publish_time, message)], schemas."""

    def __init__(self, path: Path) -> None:
        self.msgs: dict[str, list] = defaultdict(list)
        self.schemas: dict[str, str] = {}
        with path.open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            self.stats = dict(summary.statistics.channel_message_counts)
            self.topic_of = {c.id: c.topic for c in summary.channels.values()}
            for schema, channel, m, msg in reader.iter_decoded_messages(log_time_order=True):
                self.schemas[channel.topic] = schema.name
                self.msgs[channel.topic].append((m.log_time, m.publish_time, msg))
            self.metadata = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
            self.attachments = {a.name: a.data for a in reader.iter_attachments()}

    def tf(self, child: str) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) translations and (N, 4) wxyz rotations of ``child``, one per /tf message."""
        p, q = [], []
        for _, _, msg in self.msgs["/tf"]:
            (tr,) = [x for x in msg.transforms if x.child_frame_id == child]
            p.append((tr.translation.x, tr.translation.y, tr.translation.z))
            r = tr.rotation
            q.append((r.w, r.x, r.y, r.z))
        return np.array(p), np.array(q)

    def fix(self, topic: str) -> np.ndarray:
        return np.array([(m.latitude, m.longitude, m.altitude) for _, _, m in self.msgs[topic]])


def _run(out: Path, preset: str, *sets: str) -> Log:
    argv = ["run", preset, "--set", "duration=6", "--out", str(out)]
    for s in sets:
        argv += ["--set", s]
    assert cli.main(argv) in (0, 1)  # 6 s do not converge: exit 1 is fine
    return Log.load_npz(out / "log.npz")


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """A 6 s run with the full covariance logged, exported through the CLI."""
    root = tmp_path_factory.mktemp("mcap")
    log = _run(root / "run", PRESET, "ekf.log_covariance=true")
    out = root / "run.mcap"
    assert cli.main(["export", str(root / "run"), "--mcap", str(out)]) == 0
    return log, Read(out), root


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """A 6 s three-vehicle run (sigmas only), exported with another origin."""
    root = tmp_path_factory.mktemp("mcap_fleet")
    log = _run(root / "run", FLEET)
    summary = mcap_export.export_mcap(root / "run", root / "fleet.mcap", origin=ORIGIN)
    return log, Read(root / "fleet.mcap"), summary


def test_channels_schemas_and_counts(single):
    log, r, _ = single
    n = len(log)
    expected = {"/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate"}
    expected |= {t: "foxglove.LocationFix" for t in ROW_TOPICS[2:5]}
    expected["/uav0/standoff"] = "standoff_mj.Standoff"
    for topic, schema in expected.items():
        assert r.schemas[topic] == schema, topic
        assert len(r.msgs[topic]) == n, topic  # one per log row
    # Every numeric column but the time axis, as a LogSample per row or per detection.
    events = {"detections", "det_cam_pos", "det_cam_rot", "det_ground"}
    for name in log.arrays:
        if name == "t":
            assert "/log/t" not in r.msgs
            continue
        topic = f"/log/{name}"
        assert r.schemas[topic] == "standoff_mj.LogSample", topic
        assert len(r.msgs[topic]) == (len(log.detections) if name in events else n), topic
    assert set(r.msgs) == set(expected) | {f"/log/{k}" for k in log.arrays if k != "t"}
    # The file's own statistics agree with what was read.
    assert {r.topic_of[c]: k for c, k in r.stats.items()} == {t: len(m) for t, m in r.msgs.items()}
    # Simulated time in ns, log time = publish time, on every per-row channel.
    ns = np.round(log.t * 1e9).astype(np.int64)
    for topic in ROW_TOPICS + ("/log/uav_pos",):
        assert [m[0] for m in r.msgs[topic]] == ns.tolist(), topic
        assert all(m[0] == m[1] for m in r.msgs[topic]), topic
    # The run's files travel along; no camera images are stored, so none are exported.
    assert set(r.attachments) == {"scenario.toml", "metrics.json"}
    assert r.metadata["run"]["origin"] == str(DEFAULT_ORIGIN)
    assert r.metadata["log_columns"]["uav_pos"] == "3"
    assert r.metadata["log_columns"]["target_est_cov"] == "6x6"
    assert not any("Image" in s for s in r.schemas.values())


def test_tf_is_the_logged_pose(single):
    log, r, _ = single
    # float64 -> protobuf double -> float64 is lossless (both IEEE-754 binary64) and the
    # export does no arithmetic on positions or the vehicle's quaternion (only reorders
    # wxyz -> xyzw), so these are exact, not within a tolerance.
    p, q = r.tf("uav0")
    np.testing.assert_array_equal(p, log.uav_pos)
    np.testing.assert_array_equal(q, log.uav_quat)
    p, q = r.tf("target")
    np.testing.assert_array_equal(p, log.target_pos)
    np.testing.assert_array_equal(q, quat_from_yaw_array(log.target_yaw))
    parents = {(x.parent_frame_id, x.child_frame_id) for x in r.msgs["/tf"][0][2].transforms}
    assert parents == {("world", "uav0"), ("uav0", "uav0/gimbal"), ("world", "target")}


def test_gimbal_frame_is_the_logged_camera_pose(single):
    log, r, _ = single
    mount, q_bc = r.tf("uav0/gimbal")
    np.testing.assert_array_equal(mount, np.tile([0.0, 0.0, -0.06], (len(log), 1)))  # the MJCF
    # World camera orientation R_wb R_bc = R(pan, tilt) of the logged gimbal: quaternion
    # products and Shepperd's extraction round at ~1e-16 per step, so 1e-12.
    R_wc = quat_array_to_mat(log.uav_quat) @ quat_array_to_mat(q_bc)
    R_log = np.array([rotation_pan_tilt(*g) for g in log.gimbal]).reshape(-1, 3, 3)
    np.testing.assert_allclose(R_wc, R_log, rtol=0, atol=1e-12)
    # The camera position it implies is the one logged at each capture (exact sums of the
    # same terms up to ~1e-13 m at 1 km).
    i = np.searchsorted(log.t, log.detections[:, 0])
    assert len(i) > 50 and np.array_equal(log.t[i], log.detections[:, 0])
    cam = log.uav_pos[i] + quat_array_to_mat(log.uav_quat[i]) @ mount[0]
    np.testing.assert_allclose(cam, log.det_cam_pos, rtol=0, atol=1e-9)


def test_location_fix_is_enu_to_geodetic_of_the_log(single):
    log, r, _ = single
    # The same vectorised pymap3d call on the same float64 positions: exact.
    for topic, p in (("/uav0/fix", log.uav_pos), ("/target/fix", log.target_pos),
                     ("/target/estimate/fix", log.target_est_pos)):  # fmt: skip
        np.testing.assert_array_equal(r.fix(topic), np.stack(enu_to_geodetic(DEFAULT_ORIGIN, p), 1))
    # The estimate's covariance is the logged position block, ENU [m^2], as Foxglove reads it.
    cov = np.array([m.position_covariance for _, _, m in r.msgs["/target/estimate/fix"]])
    np.testing.assert_array_equal(cov, log.target_est_cov[:, :3, :3].reshape(-1, 9))
    assert r.msgs["/target/estimate/fix"][-1][2].position_covariance_type == 3  # KNOWN
    assert r.msgs["/uav0/fix"][-1][2].position_covariance_type == 0  # UNKNOWN


def test_standoff_is_the_metrics_geometry(single):
    log, r, _ = single
    msgs = [m for _, _, m in r.msgs["/uav0/standoff"]]
    rel = log.uav_pos - log.target_pos
    d = np.hypot(rel[:, 0], rel[:, 1])  # as sim.metrics.compute_metrics: exact
    np.testing.assert_array_equal([m.distance_m for m in msgs], d)
    np.testing.assert_array_equal([m.error_m for m in msgs], d - log.meta["radius"])
    np.testing.assert_array_equal([m.range_m for m in msgs], np.linalg.norm(rel, axis=1))
    assert all(math.isnan(m.height_error_m) for m in msgs)  # 2-D: no height to hold
    np.testing.assert_array_equal([m.t for m in msgs], log.t)


def test_log_columns_are_the_log(single):
    log, r, _ = single
    for name in ("uav_pos", "track_status", "target_est_std", "target_est_cov", "gimbal"):
        got = np.array([list(m.value) for _, _, m in r.msgs[f"/log/{name}"]])
        want = log.arrays[name].reshape(len(log), -1)
        np.testing.assert_array_equal(got, want)  # NaN where the log has NaN
        np.testing.assert_array_equal([m.t for _, _, m in r.msgs[f"/log/{name}"]], log.t)
    det = r.msgs["/log/detections"]
    np.testing.assert_array_equal([m.t for _, _, m in det], log.detections[:, 0])
    np.testing.assert_array_equal([list(m.value) for _, _, m in det], log.detections)
    assert [m[0] for m in det] == np.round(log.detections[:, 0] * 1e9).astype(np.int64).tolist()


def test_scene(single):
    log, r, _ = single
    last = len(log) - 1
    ents = {e.id: e for e in r.msgs["/scene"][last][2].entities}
    assert {"uav0", "uav0/gimbal", "target", "standoff_circle", "trail/uav0", "trail/target",
            "target_estimate"} <= set(ents)  # fmt: skip
    assert ents["uav0"].frame_locked and ents["uav0"].frame_id == "uav0"
    assert ents["target"].frame_id == "target"
    # Standoff circle: radius R around the target, at the altitude flown (2-D).
    (circle,) = ents["standoff_circle"].lines
    pts = np.array([(p.x, p.y, p.z) for p in circle.points])
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), log.meta["radius"], rtol=1e-12)
    c = circle.pose.position
    assert (c.x, c.y) == tuple(log.target_pos[last, :2]) and c.z == 100.0
    # Trails end at the current position and span at most the trail length (30 s here).
    (trail,) = ents["trail/uav0"].lines
    assert (trail.points[-1].x, trail.points[-1].y) == tuple(log.uav_pos[last, :2])
    # The estimate's 2-sigma ellipse: the eigenvalues of the logged x-y covariance.
    est = ents["target_estimate"]
    assert tuple(v for v in (est.spheres[0].pose.position.x, est.spheres[0].pose.position.y)) == (
        tuple(log.target_est_pos[last, :2])
    )
    (ellipse,) = est.lines
    pts = np.array([(p.x, p.y) for p in ellipse.points])
    sig = np.sqrt(np.linalg.eigvalsh(log.target_est_cov[last, :2, :2]))
    np.testing.assert_allclose(np.abs(pts).max(axis=0), 2.0 * sig[::-1], rtol=1e-12)


def test_fleet_exports_one_transform_per_vehicle(fleet):
    log, r, summary = fleet
    v = log.fleet_pos.shape[1]
    assert v == 3 and summary.vehicles == ("uav0", "uav1", "uav2")
    for msg in (m for _, _, m in r.msgs["/tf"]):
        children = [x.child_frame_id for x in msg.transforms]
        assert sorted(children) == sorted(
            [f"uav{k}" for k in range(v)] + [f"uav{k}/gimbal" for k in range(v)] + ["target"]
        )
    for k in range(v):
        p, q = r.tf(f"uav{k}")
        np.testing.assert_array_equal(p, log.fleet_pos[:, k])  # exact, as for one vehicle
        if k:  # attitude not logged for further vehicles: world-aligned frames
            np.testing.assert_array_equal(q, np.tile([1.0, 0, 0, 0], (len(log), 1)))
        np.testing.assert_array_equal(
            r.fix(f"/uav{k}/fix"), np.stack(enu_to_geodetic(ORIGIN, log.fleet_pos[:, k]), 1)
        )
        assert len(r.msgs[f"/uav{k}/fix"]) == len(r.msgs[f"/uav{k}/standoff"]) == len(log)
    assert r.metadata["run"]["origin"] == str(ORIGIN)
    assert dict(summary.channels) == {t: len(m) for t, m in r.msgs.items()}
    assert summary.schemas["/uav2/fix"] == "foxglove.LocationFix"
    assert any("camera frames" in s for s in summary.skipped)
    # Sigmas only (no covariance logged): the ellipse is axis-aligned, 2 sigma.
    last = len(log) - 1
    est = {e.id: e for e in r.msgs["/scene"][last][2].entities}["target_estimate"]
    pts = np.array([(p.x, p.y) for p in est.lines[0].points])
    np.testing.assert_allclose(np.abs(pts).max(axis=0), 2.0 * log.target_est_std[last, :2])
    cov = r.msgs["/target/estimate/fix"][last][2]
    assert cov.position_covariance_type == 2  # DIAGONAL_KNOWN
    assert {f"uav{k}/estimate" for k in range(v)} <= set(
        e.id for e in r.msgs["/scene"][last][2].entities
    )


def _nothing_written(folder: Path, before: set[Path]) -> None:
    assert set(folder.iterdir()) == before, "a file was left behind"


@pytest.mark.parametrize(
    "make, named",
    [
        (lambda d: d / "no-such-run", "no-such-run"),
        (lambda d: d, "no log.npz"),  # a folder without a log
    ],
)
def test_bad_run_dir_exits_2_naming_it(tmp_path, capsys, make, named):
    run_dir = make(tmp_path)
    before = set(tmp_path.iterdir())
    out = tmp_path / "out.mcap"
    assert cli.main(["export", str(run_dir), "--mcap", str(out)]) == 2
    err = capsys.readouterr().err
    assert named in err and len(err.strip().splitlines()) == 1, err
    _nothing_written(tmp_path, before)


def test_bad_output_or_value_exits_2_and_writes_nothing(single, tmp_path, capsys):
    run_dir = single[2] / "run"
    foreign = tmp_path / "notes.mcap"
    foreign.write_text("not mcap")
    before = set(tmp_path.iterdir())
    for argv, named in (
        (["--mcap", str(tmp_path / "missing" / "x.mcap")], "missing"),
        (["--mcap", str(tmp_path)], "is a folder"),
        (["--mcap", str(foreign)], "not an MCAP file"),
        (["--mcap", str(tmp_path / "x.mcap"), "--origin", "95,0"], "95"),
        (["--mcap", str(tmp_path / "x.mcap"), "--trail", "-1"], "-1"),
        ([], "--mcap"),
    ):
        assert cli.main(["export", str(run_dir), *argv]) == 2, argv
        err = capsys.readouterr().err
        assert named in err and len(err.strip().splitlines()) == 1, (argv, err)
    _nothing_written(tmp_path, before)
    assert foreign.read_text() == "not mcap"


def test_a_failed_export_leaves_nothing(single, tmp_path, monkeypatch):
    """Written beside OUT and renamed at the end: an error midway leaves no file, and an
    earlier export in its place untouched."""
    run_dir = single[2] / "run"
    out = tmp_path / "run.mcap"
    mcap_export.export_mcap(run_dir, out)
    old = out.read_bytes()

    def boom(*a, **k):
        raise RuntimeError("midway")

    monkeypatch.setattr(mcap_export._Scene, "update", boom)
    with pytest.raises(RuntimeError, match="midway"):
        mcap_export.export_mcap(run_dir, out)
    assert out.read_bytes() == old and set(tmp_path.iterdir()) == {out}
    out.unlink()
    with pytest.raises(RuntimeError, match="midway"):
        mcap_export.export_mcap(run_dir, out)
    assert not any(tmp_path.iterdir())


def test_quaternion_reorder_is_the_one_place():
    q = mcap_export.quaternion_xyzw((0.5, -0.5, 0.25, math.sqrt(1 - 0.5625)))
    assert (q.x, q.y, q.z, q.w) == (-0.5, 0.25, math.sqrt(1 - 0.5625), 0.5)


def test_the_layout_names_only_exported_topics(single, fleet):
    """docs/foxglove-layout.json: valid JSON, every topic it plots or shows is written by
    the export of a run (a one-vehicle one, or a fleet's for uav1, uav2)."""
    import json

    layout = json.loads(
        (Path(__file__).resolve().parent.parent / "docs/foxglove-layout.json").read_text()
    )
    written = set(single[1].msgs) | set(fleet[1].msgs)
    used = set()
    for panel in layout["configById"].values():
        used |= {p["value"].split(".")[0] for p in panel.get("paths", [])}
        used |= set(panel.get("topics", {})) | set(panel.get("topicColors", {}))
        used |= {panel["followTopic"]} if "followTopic" in panel else set()
    assert used and used <= written, used - written

    # Every panel the tree names is configured.
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert set(leaves(layout["layout"])) == set(layout["configById"])


def test_run_with_mcap_writes_the_export_of_its_own_log(tmp_path, capsys):
    # `run --mcap` is `export` of the run it just wrote: the same file.
    out, path = tmp_path / "run", tmp_path / "run.mcap"
    code = cli.main(["run", "paper-2d-static", "--set", "duration=2", "--no-plots",
                     "--out", str(out), "--mcap", str(path)])  # fmt: skip
    assert code in (0, 1)  # 1: not converged in 2 s
    again = tmp_path / "again.mcap"
    assert cli.main(["export", str(out), "--mcap", str(again)]) == 0
    with path.open("rb") as a, again.open("rb") as b:
        ra, rb = make_reader(a), make_reader(b)
        sa, sb = ra.get_summary(), rb.get_summary()
        assert sa.statistics.channel_message_counts == sb.statistics.channel_message_counts
        assert sa.statistics.message_count > 0


def test_run_with_an_unwritable_mcap_exits_2_before_flying(tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(["run", "paper-2d-static", "--set", "duration=2", "--out", str(out),
                     "--mcap", str(tmp_path / "no-such-folder" / "x.mcap")])  # fmt: skip
    assert code == 2
    assert "no-such-folder" in capsys.readouterr().err
    assert not out.exists()
