<?xml version="1.0" encoding="UTF-8"?>
<!-- The ring has priority over entering traffic (roundabout element). -->
<edges>
    <edge id="ring_east_north" from="r_east" to="r_north" numLanes="2" speed="11.11" priority="3" shape="30.00,0.00 29.74,3.92 28.98,7.76 27.72,11.48 25.98,15.00 23.80,18.26 21.21,21.21 18.26,23.80 15.00,25.98 11.48,27.72 7.76,28.98 3.92,29.74 0.00,30.00"/>
    <edge id="ring_north_west" from="r_north" to="r_west" numLanes="2" speed="11.11" priority="3" shape="0.00,30.00 -3.92,29.74 -7.76,28.98 -11.48,27.72 -15.00,25.98 -18.26,23.80 -21.21,21.21 -23.80,18.26 -25.98,15.00 -27.72,11.48 -28.98,7.76 -29.74,3.92 -30.00,0.00"/>
    <edge id="ring_west_south" from="r_west" to="r_south" numLanes="2" speed="11.11" priority="3" shape="-30.00,0.00 -29.74,-3.92 -28.98,-7.76 -27.72,-11.48 -25.98,-15.00 -23.80,-18.26 -21.21,-21.21 -18.26,-23.80 -15.00,-25.98 -11.48,-27.72 -7.76,-28.98 -3.92,-29.74 -0.00,-30.00"/>
    <edge id="ring_south_east" from="r_south" to="r_east" numLanes="2" speed="11.11" priority="3" shape="-0.00,-30.00 3.92,-29.74 7.76,-28.98 11.48,-27.72 15.00,-25.98 18.26,-23.80 21.21,-21.21 23.80,-18.26 25.98,-15.00 27.72,-11.48 28.98,-7.76 29.74,-3.92 30.00,-0.00"/>
    <edge id="east_in"  from="o_east" to="r_east" numLanes="2" speed="13.89" priority="1"/>
    <edge id="east_out" from="r_east" to="o_east" numLanes="2" speed="13.89" priority="1"/>
    <edge id="north_in"  from="o_north" to="r_north" numLanes="2" speed="13.89" priority="1"/>
    <edge id="north_out" from="r_north" to="o_north" numLanes="2" speed="13.89" priority="1"/>
    <edge id="west_in"  from="o_west" to="r_west" numLanes="2" speed="13.89" priority="1"/>
    <edge id="west_out" from="r_west" to="o_west" numLanes="2" speed="13.89" priority="1"/>
    <edge id="south_in"  from="o_south" to="r_south" numLanes="2" speed="13.89" priority="1"/>
    <edge id="south_out" from="r_south" to="o_south" numLanes="2" speed="13.89" priority="1"/>
    <roundabout nodes="r_east r_north r_west r_south" edges="ring_east_north ring_north_west ring_west_south ring_south_east"/>
</edges>
