<?xml version="1.0" encoding="UTF-8"?>
<!-- Roundabout: four arms (2 lanes each way) on a 2-lane ring, counter-clockwise. -->
<nodes>
    <node id="r_east" x="33.50" y="0.00" type="priority"/>
    <node id="o_east" x="133.50" y="0.00"/>
    <node id="r_north" x="0.00" y="33.50" type="priority"/>
    <node id="o_north" x="0.00" y="133.50"/>
    <node id="r_west" x="-33.50" y="0.00" type="priority"/>
    <node id="o_west" x="-133.50" y="0.00"/>
    <node id="r_south" x="-0.00" y="-33.50" type="priority"/>
    <node id="o_south" x="-0.00" y="-133.50"/>
</nodes>
