<?xml version="1.0"?>
<!-- seaskin MAVLink dialect: everything in common.xml plus GRIP_WRENCH.
     The Python module is generated from this file with pymavlink's mavgen
     (seaskin_gateway.mavlink.dialect.load); id 52710 is unused by the dialects
     pymavlink ships (checked against all.xml). Forces are in N and torque in N.m
     (MAVLink's units list has neither, so they are stated in the descriptions). -->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="SEASKIN_WRENCH_FLAG" bitmask="true">
      <description>Conditions attached to a grip wrench (seaskin_gateway.core.types.Flag, in order).</description>
      <entry value="1" name="SEASKIN_WRENCH_FLAG_SATURATED"><description>A taxel channel at ADC full scale.</description></entry>
      <entry value="2" name="SEASKIN_WRENCH_FLAG_OVERLOAD"><description>A wrench component beyond its configured limit.</description></entry>
      <entry value="4" name="SEASKIN_WRENCH_FLAG_STALE"><description>No complete sample within the timeout before this one.</description></entry>
      <entry value="8" name="SEASKIN_WRENCH_FLAG_BASELINE_UNSETTLED"><description>No baseline yet, or in a pressure transient.</description></entry>
      <entry value="16" name="SEASKIN_WRENCH_FLAG_DEPTH_UNKNOWN"><description>No valid DEPTH reading recently.</description></entry>
      <entry value="32" name="SEASKIN_WRENCH_FLAG_OUT_OF_DISTRIBUTION"><description>Taxel pattern far from the model's training data.</description></entry>
      <entry value="64" name="SEASKIN_WRENCH_FLAG_SENSOR_FAULT"><description>Skin status error bits or depth sensor fault.</description></entry>
      <entry value="128" name="SEASKIN_WRENCH_FLAG_CONTACT"><description>The contact detector says the skin is loaded.</description></entry>
      <entry value="256" name="SEASKIN_WRENCH_FLAG_NO_MODEL"><description>No model for this skin: the wrench is NaN.</description></entry>
      <entry value="512" name="SEASKIN_WRENCH_FLAG_TAXEL_DRIFT"><description>A taxel's baseline moved off the skin's common patterns since the last tare.</description></entry>
      <entry value="1024" name="SEASKIN_WRENCH_FLAG_TAXEL_STUCK"><description>A taxel has repeated its exact reading for flags.stuck_s: a dead channel.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="52710" name="GRIP_WRENCH">
      <description>One finger's grip wrench from the seaskin tactile gateway, in the skin frame (z the outward normal), raw and filtered.</description>
      <field type="uint64_t" name="time_usec" units="us">Bus time of the sample's first CAN frame (UNIX epoch when the bus clock is).</field>
      <field type="uint8_t" name="finger">Finger index: the skin's CAN node number.</field>
      <field type="uint8_t" name="seq">The sample's 8-bit sequence number.</field>
      <field type="uint16_t" name="flags" enum="SEASKIN_WRENCH_FLAG" display="bitmask">Flags.</field>
      <field type="float" name="fx">Force along x, N (raw estimate).</field>
      <field type="float" name="fy">Force along y, N (raw estimate).</field>
      <field type="float" name="fz">Force along z (normal), N (raw estimate).</field>
      <field type="float" name="tz">Torque about z, N.m (raw estimate).</field>
      <field type="float" name="fx_filtered">Force along x, N (filtered).</field>
      <field type="float" name="fy_filtered">Force along y, N (filtered).</field>
      <field type="float" name="fz_filtered">Force along z, N (filtered).</field>
      <field type="float" name="tz_filtered">Torque about z, N.m (filtered).</field>
      <field type="float" name="depth_pa" units="Pa">Absolute pressure at the sample, NaN when unknown.</field>
    </message>
  </messages>
</mavlink>
