<?xml version="1.0" encoding="UTF-8"?>
<!-- Every approach lane feeds the neck (the lanes converge as in MetaDrive, so no lane is a
     dead end) and the neck fans out to every exit lane. -->
<connections>
    <connection from="we_in" to="we_neck" fromLane="0" toLane="0"/>
    <connection from="we_in" to="we_neck" fromLane="1" toLane="0"/>
    <connection from="we_in" to="we_neck" fromLane="2" toLane="0"/>
    <connection from="we_in" to="we_neck" fromLane="3" toLane="0"/>
    <connection from="we_neck" to="we_out" fromLane="0" toLane="0"/>
    <connection from="we_neck" to="we_out" fromLane="0" toLane="1"/>
    <connection from="we_neck" to="we_out" fromLane="0" toLane="2"/>
    <connection from="we_neck" to="we_out" fromLane="0" toLane="3"/>
    <connection from="ew_in" to="ew_neck" fromLane="0" toLane="0"/>
    <connection from="ew_in" to="ew_neck" fromLane="1" toLane="0"/>
    <connection from="ew_in" to="ew_neck" fromLane="2" toLane="0"/>
    <connection from="ew_in" to="ew_neck" fromLane="3" toLane="0"/>
    <connection from="ew_neck" to="ew_out" fromLane="0" toLane="0"/>
    <connection from="ew_neck" to="ew_out" fromLane="0" toLane="1"/>
    <connection from="ew_neck" to="ew_out" fromLane="0" toLane="2"/>
    <connection from="ew_neck" to="ew_out" fromLane="0" toLane="3"/>
</connections>
