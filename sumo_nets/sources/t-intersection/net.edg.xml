<?xml version="1.0" encoding="UTF-8"?>
<!-- Main road priority 3, minor road priority 1: netconvert makes the minor arm yield. -->
<edges>
    <edge id="w_in"  from="west"   to="centre" numLanes="2" speed="13.89" priority="3"/>
    <edge id="w_out" from="centre" to="west"   numLanes="2" speed="13.89" priority="3"/>
    <edge id="e_in"  from="east"   to="centre" numLanes="2" speed="13.89" priority="3"/>
    <edge id="e_out" from="centre" to="east"   numLanes="2" speed="13.89" priority="3"/>
    <edge id="s_in"  from="south"  to="centre" numLanes="2" speed="13.89" priority="1"/>
    <edge id="s_out" from="centre" to="south"  numLanes="2" speed="13.89" priority="1"/>
</edges>
