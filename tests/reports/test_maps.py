"""Road-network and trajectory maps write real, non-blank images."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from reports.maps import FigureError, draw_network, plot_trajectories
from reports.records import RunDir

# A small plus-shaped crossing: two lanes each way on both roads, a square junction.
W = 3.5
LANES = [([(-60.0, -1.75), (-10.0, -1.75)], W), ([(-10.0, 1.75), (-60.0, 1.75)], W),
         ([(10.0, -1.75), (60.0, -1.75)], W), ([(60.0, 1.75), (10.0, 1.75)], W),
         ([(1.75, -60.0), (1.75, -10.0)], W), ([(-1.75, -10.0), (-1.75, -60.0)], W),
         ([(1.75, 10.0), (1.75, 30.0), (5.0, 60.0)], W),  # a bend, for the mitre joins
         ([(-1.75, 60.0), (-1.75, 10.0)], W)]
JUNCTIONS = [[(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)]]
DEST = {"east": (60.0, -1.75), "north": (5.0, 60.0)}


def assert_real_png(path):
    assert path.is_file() and path.stat().st_size > 1000
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    q = (img[..., :3] * 255).round().astype(np.int64)
    colours = np.unique(q[..., 0] * 65536 + q[..., 1] * 256 + q[..., 2])
    assert len(colours) > 10  # not one colour
    return img


def test_draw_network_png(tmp_path):
    out = draw_network(LANES, tmp_path / "net.png", junctions=JUNCTIONS,
                       spawn_xy=[(-55.0, -1.75), (1.75, -55.0)], destinations=DEST, title="x")
    assert out == tmp_path / "net.png"
    img = assert_real_png(out)
    # the road grey is present
    grey = np.all(np.abs(img[..., :3] - 0x8C / 255) < 0.02, axis=-1)
    assert grey.mean() > 0.01


def test_draw_network_returns_axes_and_other_formats(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    assert draw_network(LANES, ax=ax) is ax
    assert len(ax.collections) >= 2  # road polygons + lane markings
    plt.close(fig)
    # vector output: each lane adds a road path to the SVG; the PDF has a page
    import xml.etree.ElementTree as ET

    def svg_paths(lanes):
        svg = ET.parse(draw_network(lanes, tmp_path / "n.svg"))
        return sum(e.tag.endswith("path") for e in svg.iter())

    assert svg_paths(LANES) - svg_paths(LANES[:1]) >= len(LANES) - 1  # a path per lane
    pdf = draw_network(LANES, tmp_path / "n.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and pdf.count(b"/Type /Page\n") + pdf.count(
        b"/Type /Page ") + pdf.count(b"/Type /Page>") >= 1
    with pytest.raises(FigureError, match=r"\.png"):
        draw_network(LANES, tmp_path / "n.gif")


def test_real_network_draws(tmp_path):
    from sumo_nets import load_geometry

    geo = load_geometry("roundabout")
    out = draw_network(geo.lane_shapes, tmp_path / "r.png", junctions=geo.junction_shapes,
                       spawn_xy=[s.xy for s in geo.slots], destinations=geo.destination_xy,
                       title="roundabout")
    assert_real_png(out)


@pytest.fixture
def drive_run(tmp_path):
    cfg = dict(scenario="cross", policy="random", emotion="both", horizon=50, num_agents=2,
               decision_repeat=5, step_length=0.1)
    run = RunDir.create(tmp_path / "run", world="drive", command="test", config=cfg, seed=1)
    common = dict(distance_m=10.0, mean_speed_kmh=20.0, irrational=0, mean_emotion=0.1,
                  max_emotion=0.2, entry="w", exit="e")
    eps, traj = [], []
    # agent "a" lives twice in episode 0 (id reused): crash, then success
    lives = [("a", 0, 20, "crash", (-60, -1.75), (-20, -1.75)),
             ("a", 25, 45, "success", (1.75, -60), (1.75, -12)),
             ("b", 0, 40, "off_route", (60, 1.75), (12, 1.75))]
    for agent, s0, s1, outcome, (x0, y0), (x1, y1) in lives:
        eps.append(dict(episode=0, agent=agent, spawn_step=s0, end_step=s1, outcome=outcome,
                        **{"return": 1.0}, **common, end_x=x1, end_y=y1))
        for st in range(s0, s1 + 1, 5):
            f = (st - s0) / (s1 - s0)
            traj.append(dict(episode=0, agent=agent, step=st, x=x0 + f * (x1 - x0),
                             y=y0 + f * (y1 - y0)))
    eps.append(dict(episode=1, agent="a", spawn_step=0, end_step=5, outcome="timeout",
                    **{"return": 1.0}, **common, end_x=0.0, end_y=0.0))
    run.append_rows("episodes.csv", eps)
    run.append_rows("trajectories.csv", traj)
    run.set_status("complete")
    return run.path


def test_plot_trajectories_png(drive_run, tmp_path):
    out = plot_trajectories(drive_run, LANES, tmp_path / "traj.png", junctions=JUNCTIONS)
    img = assert_real_png(out)
    red = (img[..., 0] > 0.75) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    assert red.any()  # the crash dot


def test_plot_trajectories_splits_reused_ids(drive_run, tmp_path, monkeypatch):
    import reports.maps as figs

    seen = []
    real = figs._segments_by_life
    monkeypatch.setattr(figs, "_segments_by_life",
                        lambda traj, lives: seen.append(real(traj, lives)) or seen[-1])
    plot_trajectories(drive_run, LANES, tmp_path / "t.png")
    pieces = {len(s) for s in seen}
    assert pieces == {1, 2}  # agent "a": two lives, no line jumping between them


def test_plot_trajectories_errors(drive_run, tmp_path):
    with pytest.raises(FigureError, match="no episode 7"):
        plot_trajectories(drive_run, LANES, tmp_path / "t.png", episode=7)
    with pytest.raises(FigureError, match=r"\.svg"):
        plot_trajectories(drive_run, LANES, tmp_path / "t.jpeg")
    (drive_run / "trajectories.csv").unlink()
    with pytest.raises(ValueError, match="trajectories.csv"):
        plot_trajectories(drive_run, LANES, tmp_path / "t.png")
