"""The road networks, read back with sumolib: geometry, priorities, the build cache."""

import shutil

import numpy as np
import pytest
import sumolib

from sumo_nets import build, build_network, list_networks
from sumo_nets.scenarios import SCENARIOS, load_geometry


def read(name):
    return sumolib.net.readNet(str(build_network(name)), withInternal=False)


def test_all_scenarios_have_networks():
    assert set(SCENARIOS) == set(list_networks())
    assert {"bottleneck", "t-intersection", "roundabout"} <= set(SCENARIOS)  # these ship


def test_bottleneck_four_lanes_narrow_to_one_each_way():
    net = read("bottleneck")
    for d in ("we", "ew"):
        assert net.getEdge(f"{d}_in").getLaneNumber() == 4
        assert net.getEdge(f"{d}_neck").getLaneNumber() == 1
        assert net.getEdge(f"{d}_out").getLaneNumber() == 4
        # every approach lane feeds the neck: no lane of the approach is a dead end
        for lane in net.getEdge(f"{d}_in").getLanes():
            assert {c.getTo().getID() for c in lane.getOutgoing()} == {f"{d}_neck"}
    assert net.getEdge("we_neck").getLength() == pytest.approx(20.0, abs=1.0)
    assert net.getEdge("ew_neck").getLength() == pytest.approx(20.0, abs=1.0)
    # the lanes taper into the neck: no internal lane turns by more than 30 degrees
    full = sumolib.net.readNet(str(build_network("bottleneck")), withInternal=True)
    for edge in full.getEdges(withInternal=True):
        for lane in edge.getLanes():
            pts = np.asarray(lane.getShape())
            d = np.diff(pts, axis=0)
            heading = np.degrees(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0])))
            assert heading.max() <= 30.0, lane.getID()
    # the two directions run opposite each other
    assert net.getEdge("we_in").getFromNode().getID() == net.getEdge("ew_out").getToNode().getID()


def test_t_intersection_three_arms_minor_yields():
    net = read("t-intersection")
    centre = net.getNode("centre")
    assert len(centre.getIncoming()) == 3 and len(centre.getOutgoing()) == 3
    for e in ("w_in", "e_in", "w_out", "e_out", "s_in", "s_out"):
        assert net.getEdge(e).getLaneNumber() == 2
    states = {}
    for conn in centre.getConnections():
        states.setdefault(conn.getFrom().getID(), set()).add(conn.getState())
    assert states["s_in"] <= {"m", "s"}, states  # minor arm yields (or stops)
    assert "M" in states["w_in"] and "M" in states["e_in"]
    # the minor road's left turn (to the west) crosses the eastbound main-road lanes
    turns = {conn.getTo().getID(): conn.getDirection()
             for conn in centre.getConnections() if conn.getFrom().getID() == "s_in"}
    assert turns == {"e_out": "r", "w_out": "l"}


def test_roundabout_two_lane_ring_four_arms():
    net = read("roundabout")
    rounds = net.getRoundabouts()
    assert len(rounds) == 1
    ring_edges = rounds[0].getEdges()
    assert len(ring_edges) == 4
    for eid in ring_edges:
        assert net.getEdge(eid).getLaneNumber() == 2
    arms = [e for e in net.getEdges() if e.getID().endswith("_in")]
    assert len(arms) == 4
    for arm in arms:
        assert arm.getLaneNumber() == 2
    # MetaDrive's inner radius: the inner edge of the inner ring lane is 30 m from the centre
    for eid in ring_edges:
        inner = net.getEdge(eid).getLanes()[1]
        r = np.hypot(*np.asarray(inner.getShape()).T) - inner.getWidth() / 2
        assert r.min() == pytest.approx(30.0, abs=0.5) and r.max() < 31.0


def test_spawn_slots_lie_on_entry_lanes():
    for name, spec in SCENARIOS.items():
        geo = load_geometry(name)
        assert len(geo.slots) >= spec.num_agents
        assert {s.entry for s in geo.slots} == set(spec.movements)


def test_build_is_cached_and_rebuilt_when_source_changes(tmp_path, monkeypatch):
    src = tmp_path / "sources"
    shutil.copytree(build.SOURCES, src)
    monkeypatch.setattr(build, "SOURCES", src)
    monkeypatch.setenv("OIH_CACHE", str(tmp_path / "cache"))
    first = build_network("t-intersection")
    assert build_network("t-intersection") == first
    mtime = first.stat().st_mtime_ns
    edg = src / "t-intersection" / "net.edg.xml"
    edg.write_text(edg.read_text().replace('speed="13.89" priority="1"',
                                           'speed="10.00" priority="1"'))
    second = build_network("t-intersection")
    assert second != first and second.is_file()
    assert first.stat().st_mtime_ns == mtime
    net = sumolib.net.readNet(str(second))
    assert net.getEdge("s_in").getSpeed() == pytest.approx(10.0)


def test_unknown_network_names_valid_choices():
    with pytest.raises(ValueError, match="valid choices: bottleneck"):
        build_network("nowhere")


def test_truncated_cache_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("OIH_CACHE", str(tmp_path / "cache"))
    net = build_network("bottleneck")
    good = net.read_bytes()
    net.write_bytes(good[: len(good) // 2])
    assert build_network("bottleneck") == net
    # netconvert stamps the build time, so compare the network, not the bytes
    assert len(net.read_bytes()) == len(good)
    assert sumolib.net.readNet(str(net)).getEdge("we_neck").getLaneNumber() == 1


def test_lane_directions_follow_the_shapes():
    geo = load_geometry("bottleneck")
    rows = np.array([geo.lane_index["we_in_0"], geo.lane_index["ew_in_2"]])
    np.testing.assert_allclose(geo.lane_angles(rows, np.array([10.0, 10.0])), [0.0, np.pi],
                               atol=1e-6)
    ring = load_geometry("roundabout")
    row = ring.lane_index["ring_east_north_1"]  # counter-clockwise from the east node
    start, end = ring.lane_angles(np.array([row, row]), np.array([0.0, 1e3]))
    assert np.pi / 2 - 0.6 < start < np.pi / 2 + 0.6  # heading north at the east end
    assert abs(abs(end) - np.pi) < 0.6  # heading west at the north end
