<?xml version="1.0" encoding="UTF-8"?>
<!-- Roundabout: four arms (2 lanes each way) on a 2-lane ring, counter-clockwise. The ring
     shape has radius 30 m and its lanes lie outside it (inner radius 30 m, as MetaDrive). -->
<nodes>
    <node id="r_east" x="30.00" y="0.00" type="priority"/>
    <node id="o_east" x="130.00" y="0.00"/>
    <node id="r_north" x="0.00" y="30.00" type="priority"/>
    <node id="o_north" x="0.00" y="130.00"/>
    <node id="r_west" x="-30.00" y="0.00" type="priority"/>
    <node id="o_west" x="-130.00" y="0.00"/>
    <node id="r_south" x="-0.00" y="-30.00" type="priority"/>
    <node id="o_south" x="-0.00" y="-130.00"/>
</nodes>
