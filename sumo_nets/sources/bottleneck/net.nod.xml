<?xml version="1.0" encoding="UTF-8"?>
<!-- Bottleneck: a 4-lane road each way narrows to a 20 m single-lane neck each way and
     widens again (MetaDrive's multi-agent bottleneck). West end at x=0, east end at x=260. -->
<nodes>
    <node id="west"   x="0.0"   y="0.0" type="priority"/>
    <node id="merge"  x="120.0" y="0.0" type="zipper"/>
    <node id="split"  x="140.0" y="0.0" type="zipper"/>
    <node id="east"   x="260.0" y="0.0" type="priority"/>
</nodes>
