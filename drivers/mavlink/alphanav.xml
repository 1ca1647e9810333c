<?xml version="1.0"?>
<!--
  alphanav MAVLink dialect: common.xml plus a message for angular accelerometers and one for accelerometer
  arrays (a gyro-free INS, GFINS).

  MAVLink has no common message for angular acceleration. HIL simulators and sensor bridges that feed
  alphanav send ANGULAR_ACCELERATION beside HIGHRES_IMU (or HIL_SENSOR), with the same time_usec for the
  same epoch. Generate a sender for any language with pymavlink's mavgen from this file (see
  tools/mavgen_dialect.py and the README). The message id 52600 was unused by every dialect shipped with
  pymavlink 2.4.50, and so was 52601 (ACCEL_ARRAY). Descriptions may change; field names, types and order may not (they make the CRC_EXTRA
  every sender and receiver must agree on). New fields go after an <extensions/> tag.
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>52</dialect>
  <enums>
    <enum name="ANGULAR_ACCELERATION_FLAGS" bitmask="true">
      <description>Status bits of ANGULAR_ACCELERATION.</description>
      <entry value="1" name="ANGULAR_ACCELERATION_FLAGS_OVERRANGE"><description>At least one axis reached the sensor's measurement range.</description></entry>
      <entry value="2" name="ANGULAR_ACCELERATION_FLAGS_FAULT"><description>The sensor reports an internal fault; the values are not valid.</description></entry>
    </enum>
    <enum name="ACCEL_ARRAY_FLAGS" bitmask="true">
      <description>Status bits of ACCEL_ARRAY.</description>
      <entry value="1" name="ACCEL_ARRAY_FLAGS_OVERRANGE"><description>At least one accelerometer reached its measurement range.</description></entry>
      <entry value="2" name="ACCEL_ARRAY_FLAGS_FAULT"><description>The array reports an internal fault; the values are not valid.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="52600" name="ANGULAR_ACCELERATION">
      <description>Angular acceleration of the body relative to inertial space, measured by an angular-accelerometer triad, in the body frame FRD of the IMU (the frame of HIGHRES_IMU), SI units.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of validity of the sample (time since system boot, or UNIX Epoch time; the receiving end infers the format from the magnitude of the number). Use the clock, and for the same epoch the same value, as the HIGHRES_IMU or HIL_SENSOR of the same unit.</field>
      <field type="float" name="xacc" units="rad/s/s">Angular acceleration about the body X (forward) axis.</field>
      <field type="float" name="yacc" units="rad/s/s">Angular acceleration about the body Y (right) axis.</field>
      <field type="float" name="zacc" units="rad/s/s">Angular acceleration about the body Z (down) axis.</field>
      <field type="uint8_t" name="id" instance="true">Sensor instance, 0 for the first; matches the id of HIGHRES_IMU of the same unit.</field>
      <field type="uint8_t" name="flags" enum="ANGULAR_ACCELERATION_FLAGS" display="bitmask">Sensor status, 0 when the sample is valid. Receivers drop samples with any flag set.</field>
    </message>
    <message id="52601" name="ACCEL_ARRAY">
      <description>One epoch of an array of single-axis accelerometers (a gyro-free INS, the Y of eq. 3 of Nusbaum, Rusnak and Klein 2019): the specific force each accelerometer measures along its own sensitivity axis, SI units, in the order of the array's configuration at the receiver (positions and axes are not sent: they are the receiver's configuration, as a triad's mounting is).</description>
      <field type="uint64_t" name="time_usec" units="us">Time of validity of the epoch (time since system boot, or UNIX Epoch time; the receiving end infers the format from the magnitude of the number).</field>
      <field type="float[16]" name="f" units="m/s/s">Specific force along each accelerometer's sensitivity axis, accelerometers 1 to count; entries from count on are ignored (send 0).</field>
      <field type="uint8_t" name="count">Number of accelerometers in f (1 to 16); the receiver refuses an epoch whose count is not its configured array's.</field>
      <field type="uint8_t" name="id" instance="true">Array instance, 0 for the first.</field>
      <field type="uint8_t" name="flags" enum="ACCEL_ARRAY_FLAGS" display="bitmask">Array status, 0 when the epoch is valid. Receivers drop epochs with any flag set.</field>
    </message>
  </messages>
</mavlink>
