<?xml version="1.0" encoding="UTF-8"?>
<!-- Bottleneck: a 4-lane road each way narrows to a 20 m single-lane neck each way and
     widens again (MetaDrive's multi-agent bottleneck). West end at x=0, east end at x=280.
     The merge and split junctions have explicit 36 m tapered shapes, so the lanes taper (at most
     25 degrees) instead of swerving across a short junction; the neck between them is 20 m. -->
<nodes>
    <node id="west"   x="0.0"   y="0.0" type="priority"/>
    <node id="merge"  x="120.0" y="0.0" type="zipper" shape="90.0,-14.0 126.0,-3.5 126.0,3.5 90.0,14.0"/>
    <node id="split"  x="160.0" y="0.0" type="zipper" shape="146.0,-3.5 182.0,-14.0 182.0,14.0 146.0,3.5"/>
    <node id="east"   x="280.0" y="0.0" type="priority"/>
</nodes>
