<?xml version="1.0" encoding="UTF-8"?>
<!-- T-intersection: an east-west main road (2 lanes each way) and a minor road from the
     south (2 lanes each way) that must yield. -->
<nodes>
    <node id="west"   x="-150.0" y="0.0"/>
    <node id="centre" x="0.0"    y="0.0" type="priority"/>
    <node id="east"   x="150.0"  y="0.0"/>
    <node id="south"  x="0.0"    y="-150.0"/>
</nodes>
