<?xml version="1.0" encoding="UTF-8"?>
<!-- The ring has priority over entering traffic (roundabout element). -->
<edges>
    <edge id="ring_east_north" from="r_east" to="r_north" numLanes="2" speed="11.11" priority="3" shape="33.50,0.00 33.21,4.37 32.36,8.67 30.95,12.82 29.01,16.75 26.58,20.39 23.69,23.69 20.39,26.58 16.75,29.01 12.82,30.95 8.67,32.36 4.37,33.21 0.00,33.50"/>
    <edge id="ring_north_west" from="r_north" to="r_west" numLanes="2" speed="11.11" priority="3" shape="0.00,33.50 -4.37,33.21 -8.67,32.36 -12.82,30.95 -16.75,29.01 -20.39,26.58 -23.69,23.69 -26.58,20.39 -29.01,16.75 -30.95,12.82 -32.36,8.67 -33.21,4.37 -33.50,0.00"/>
    <edge id="ring_west_south" from="r_west" to="r_south" numLanes="2" speed="11.11" priority="3" shape="-33.50,0.00 -33.21,-4.37 -32.36,-8.67 -30.95,-12.82 -29.01,-16.75 -26.58,-20.39 -23.69,-23.69 -20.39,-26.58 -16.75,-29.01 -12.82,-30.95 -8.67,-32.36 -4.37,-33.21 -0.00,-33.50"/>
    <edge id="ring_south_east" from="r_south" to="r_east" numLanes="2" speed="11.11" priority="3" shape="-0.00,-33.50 4.37,-33.21 8.67,-32.36 12.82,-30.95 16.75,-29.01 20.39,-26.58 23.69,-23.69 26.58,-20.39 29.01,-16.75 30.95,-12.82 32.36,-8.67 33.21,-4.37 33.50,-0.00"/>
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
