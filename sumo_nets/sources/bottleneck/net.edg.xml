<?xml version="1.0" encoding="UTF-8"?>
<edges>
    <!-- eastbound -->
    <edge id="we_in"   from="west"  to="merge" numLanes="4" speed="13.89" priority="2"/>
    <edge id="we_neck" from="merge" to="split" numLanes="1" speed="13.89" priority="2"/>
    <edge id="we_out"  from="split" to="east"  numLanes="4" speed="13.89" priority="2"/>
    <!-- westbound -->
    <edge id="ew_in"   from="east"  to="split" numLanes="4" speed="13.89" priority="2"/>
    <edge id="ew_neck" from="split" to="merge" numLanes="1" speed="13.89" priority="2"/>
    <edge id="ew_out"  from="merge" to="west"  numLanes="4" speed="13.89" priority="2"/>
</edges>
