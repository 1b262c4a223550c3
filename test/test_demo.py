"""The demo's scenario is right, and `make demo`'s program passes and cleans up."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import frame_converter as fc
from frame_converter import demo
from frame_converter.processes import processes_using

ROOT = Path(__file__).resolve().parents[1]


def test_track_derivatives_match_finite_differences():
    t = np.linspace(0.0, 60.0, 13)
    h = 1e-4   # s
    track, ahead, behind = (demo.tracking_track(x) for x in (t, t + h, t - h))
    np.testing.assert_allclose(track.r_enu, demo.seed_track_enu(t), rtol=0, atol=1e-8)   # m
    np.testing.assert_allclose(track.v_enu, (ahead.r_enu - behind.r_enu) / (2 * h),
                               rtol=0, atol=1e-3)   # m/s, of ~1e4
    np.testing.assert_allclose(track.a_enu, (ahead.v_enu - behind.v_enu) / (2 * h),
                               rtol=0, atol=1e-4)   # m/s^2
    dc = (ahead.c_b_enu - behind.c_b_enu) / (2 * h)
    omega = np.swapaxes(track.c_b_enu, 1, 2) @ dc
    np.testing.assert_allclose(omega, fc.skew(track.w_b), rtol=0, atol=1e-9)   # rad/s


def test_demo_runs_and_passes(tmp_path, capsys, monkeypatch, install):
    # Without --install the demo builds this checkout in OUTPUT/ws with build_workspace,
    # the function that built the session's workspace (the `install` fixture) from the same
    # source: that build is the one it gets, not a third colcon build of the same files.
    built = []

    def build_workspace(source, workspace):
        built.append((source, workspace))
        return install

    monkeypatch.setattr(demo, 'build_workspace', build_workspace)
    assert demo.main(['--output', str(tmp_path)]) == 0
    assert built == [(ROOT, tmp_path.resolve() / 'ws')]
    out = capsys.readouterr().out
    assert 'demo passed' in out
    png = tmp_path / 'frame_converter_demo.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert str(png) in out
    # No process is left behind: nothing still runs from the demo's workspace.
    assert processes_using(tmp_path) == [] and processes_using(install) == []


def test_demo_check_can_fail(tmp_path, monkeypatch, capsys, install):
    # A wrong analytic reference must make the demo fail, with a non-zero status. (The
    # session's workspace, as the whole run's demo tests take.)
    monkeypatch.setattr(demo, 'seed_track_enu',
                        lambda t: demo.tracking_track(t).r_enu + [0.0, 0.0, 0.002])
    assert demo.main(['--output', str(tmp_path), '--install', str(install)]) == 1
    assert 'FAILED' in capsys.readouterr().out


def test_demo_bag_check_can_fail(tmp_path, monkeypatch, capsys, install):
    # convert_bag's NED output is checked on its own: 2 mm off in one message fails the demo.
    convert = demo.convert_recorded

    def off_by_2_mm(*args):
        ned, text = convert(*args)
        ned[len(ned) // 2].pose.pose.position.z += 0.002
        return ned, text

    monkeypatch.setattr(demo, 'convert_recorded', off_by_2_mm)
    assert demo.main(['--output', str(tmp_path), '--install', str(install)]) == 1
    assert "FAILED: the converted bag's NED output" in capsys.readouterr().out


def test_driver_imu_through_the_pipeline_is_the_track_attitude():
    # The simulated REP 145 driver's Imu, in process: enu/imu (ned_mode fixed) is C_b^enu0,
    # and the demo's check sees a 1e-8 rad turn of it.
    from frame_converter.pipeline import Pipeline
    t = np.linspace(0.0, 60.0, 7)
    track = demo.tracking_track(t)
    messages = demo.TrackingMessages(track, demo.Station(45.0, 45.0, 0.0))
    pipeline = Pipeline.from_values({'latitude': 45.0, 'longitude': 45.0, 'altitude': 0.0,
                                     'outputs': ['enu']})
    enu = []
    for k in range(len(t)):
        pipeline.odometry(messages.odometry(k))
        fed = pipeline.imu(messages.driver_imu(k))
        assert fed.dropped is None and not fed.skipped
        assert fed.outputs[0].header.frame_id == demo.DRIVER_FRAME
        enu.append(fed.outputs[0])
    # The driver's reference is not the origin's (but at t = 50 s, phi = 0: the satellite at
    # the station's zenith): the conversion is not a no-op.
    assert demo.rotation_angles(messages.c_b_enu_body, track.c_b_enu).max() > 1.0   # rad
    assert demo.driver_attitude_errors(enu, track.c_b_enu).max() <= demo.ATTITUDE_TOLERANCE
    turned = track.c_b_enu @ fc.rot3(1e-8)
    assert demo.driver_attitude_errors(enu, turned).min() > demo.ATTITUDE_TOLERANCE
    assert demo.driver_attitude_errors(enu[1:], track.c_b_enu).max() == np.inf
