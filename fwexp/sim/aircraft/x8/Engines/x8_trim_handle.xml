<?xml version="1.0"?>
<!-- A zero-power placeholder engine. JSBSim's trim moves the throttle only through
     engines, so the X8 needs one; the real thrust law is an external force in x8.xml. -->
<electric_engine name="x8_trim_handle">
  <power unit="WATTS"> 0.0 </power>
</electric_engine>
