<?xml version="1.0"?>
<!--
  The UltraSwarm MAVLink dialect: development.xml (common.xml plus the AVAILABLE_MODES family
  that QGroundControl's generic plugin reads) plus what a flock of coaxial helicopters needs that
  the standard set lacks.

  Id blocks (checked against pymavlink's all.xml by tests/contract/test_dialect.py):
    messages  43100 .. 43119
    MAV_CMD   43100 .. 43119
  Sizes are for MAVLink 2 payloads (<= 255 bytes).
-->
<mavlink>
  <include>development.xml</include>
  <version>3</version>
  <dialect>43</dialect>
  <enums>
    <enum name="US_NEIGHBOR_FLAGS" bitmask="true">
      <description>Validity of one neighbour entry in US_NEIGHBOR_LIST.</description>
      <entry value="1" name="US_NEIGHBOR_FLAGS_POSITION_VALID">
        <description>Position is a fresh mocap measurement.</description>
      </entry>
      <entry value="2" name="US_NEIGHBOR_FLAGS_VELOCITY_VALID">
        <description>Velocity is valid (estimated by the relay from successive positions).</description>
      </entry>
      <entry value="4" name="US_NEIGHBOR_FLAGS_YAW_VALID">
        <description>Yaw is valid.</description>
      </entry>
      <entry value="8" name="US_NEIGHBOR_FLAGS_COASTING">
        <description>The track is coasting on its last velocity: markers were lost for this frame.</description>
      </entry>
    </enum>
    <enum name="US_FLOCK_REFERENCE">
      <description>What a flock offset is measured from.</description>
      <entry value="0" name="US_FLOCK_REFERENCE_CENTROID">
        <description>The centroid of the vehicle and its valid neighbours.</description>
      </entry>
      <entry value="1" name="US_FLOCK_REFERENCE_LEADER">
        <description>The position of one leader vehicle, named by system id.</description>
      </entry>
    </enum>
    <enum name="US_FLOCK_YAW_POLICY">
      <description>How a flocking vehicle chooses its heading.</description>
      <entry value="0" name="US_FLOCK_YAW_POLICY_HOLD">
        <description>Keep the heading held when flock mode was entered.</description>
      </entry>
      <entry value="1" name="US_FLOCK_YAW_POLICY_VELOCITY">
        <description>Face the direction of the flock's mean velocity.</description>
      </entry>
      <entry value="2" name="US_FLOCK_YAW_POLICY_FIXED">
        <description>Hold the heading given with the command.</description>
      </entry>
      <entry value="3" name="US_FLOCK_YAW_POLICY_REFERENCE">
        <description>Face the flock reference (centroid or leader).</description>
      </entry>
    </enum>
    <enum name="US_FLOCK_STATE">
      <description>What a vehicle in flock mode is doing.</description>
      <entry value="0" name="US_FLOCK_STATE_FLOCKING">
        <description>Flying the flocking rules on fresh neighbour data.</description>
      </entry>
      <entry value="1" name="US_FLOCK_STATE_HOLD_STALE">
        <description>Neighbour data stale: holding at this vehicle's altitude layer.</description>
      </entry>
      <entry value="2" name="US_FLOCK_STATE_HOLD_NO_LEADER">
        <description>The leader is not heard: holding at this vehicle's altitude layer.</description>
      </entry>
    </enum>
    <enum name="US_HAL_SENSORS" bitmask="true">
      <description>Which sensor readings a HAL frame carries (the rest were not sampled this frame).</description>
      <entry value="1" name="US_HAL_SENSORS_IMU">
        <description>HIL_SENSOR gyro and accelerometer fields are fresh.</description>
      </entry>
      <entry value="2" name="US_HAL_SENSORS_MAG">
        <description>HIL_SENSOR magnetometer fields are fresh.</description>
      </entry>
      <entry value="4" name="US_HAL_SENSORS_SONAR">
        <description>A DISTANCE_SENSOR reading belongs to this frame.</description>
      </entry>
      <entry value="8" name="US_HAL_SENSORS_ROTOR_SPEED">
        <description>Rotor speed fields are fresh.</description>
      </entry>
      <entry value="16" name="US_HAL_SENSORS_BATTERY">
        <description>Battery fields are fresh.</description>
      </entry>
    </enum>
    <enum name="MAV_CMD">
      <entry value="43100" name="MAV_CMD_US_FLOCK_OFFSET" hasLocation="false" isDestination="false">
        <description>Set this vehicle's desired offset from the flock reference. Takes effect at once in flock mode and is kept for the next time flock mode is entered. Answered with COMMAND_ACK.</description>
        <param index="1" label="Reference" enum="US_FLOCK_REFERENCE">What the offset is measured from.</param>
        <param index="2" label="Leader" minValue="0" maxValue="250" increment="1">System id of the leader (with US_FLOCK_REFERENCE_LEADER), else 0.</param>
        <param index="3" label="Yaw policy" enum="US_FLOCK_YAW_POLICY">How the heading is chosen.</param>
        <param index="4" label="Yaw" units="deg" minValue="-180" maxValue="360">Heading for US_FLOCK_YAW_POLICY_FIXED, clockwise from north.</param>
        <param index="5" label="North" units="m">Offset north of the reference, arena NED.</param>
        <param index="6" label="East" units="m">Offset east of the reference, arena NED.</param>
        <param index="7" label="Down" units="m">Offset down from the reference, arena NED (negative is above).</param>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="43100" name="US_NEIGHBOR_LIST">
      <description>Tracking relay to one vehicle: the other vehicles of the flock as the motion-capture system sees them, in arena NED. A flock larger than one message holds is split into part_count messages of one relay frame (same seq and time_usec). 8 neighbours per message: 253-byte payload.</description>
      <field type="uint64_t" name="time_usec" units="us">Relay time of this frame (the vehicle's timebase after time sync; sim time in SITL).</field>
      <field type="uint16_t" name="seq">Relay frame sequence number, one per frame for this vehicle; wraps. Gaps mean lost frames.</field>
      <field type="uint8_t" name="part_index">Index of this message within the frame, 0-based.</field>
      <field type="uint8_t" name="part_count">Number of messages that make up this frame.</field>
      <field type="uint8_t" name="count">Valid entries in the arrays of this message (0..8); later entries are ignored.</field>
      <field type="uint8_t[8]" name="sysid">System id of each neighbour.</field>
      <field type="float[8]" name="x" units="m">North position.</field>
      <field type="float[8]" name="y" units="m">East position.</field>
      <field type="float[8]" name="z" units="m">Down position (negative above the arena floor).</field>
      <field type="float[8]" name="vx" units="m/s">North velocity.</field>
      <field type="float[8]" name="vy" units="m/s">East velocity.</field>
      <field type="float[8]" name="vz" units="m/s">Down velocity.</field>
      <field type="int16_t[8]" name="yaw" units="cdeg">Heading, clockwise from north, -18000..18000.</field>
      <field type="uint16_t[8]" name="age" units="ms">Age of the measurement at time_usec (capture latency plus relay hold), saturating at 65535.</field>
      <field type="uint8_t[8]" name="flags" enum="US_NEIGHBOR_FLAGS" display="bitmask">Validity of each entry.</field>
    </message>
    <message id="43101" name="US_FLOCK_STATUS">
      <description>Vehicle to GCS, a few Hz while in flock mode: what the flocking controller sees and wants.</description>
      <field type="uint64_t" name="time_usec" units="us">Vehicle time.</field>
      <field type="float" name="nearest_distance" units="m">Distance to the nearest valid neighbour; NaN when there is none.</field>
      <field type="float" name="ref_x" units="m">Flock reference north (centroid or leader).</field>
      <field type="float" name="ref_y" units="m">Flock reference east.</field>
      <field type="float" name="ref_z" units="m">Flock reference down.</field>
      <field type="float" name="offset_x" units="m">Commanded offset north.</field>
      <field type="float" name="offset_y" units="m">Commanded offset east.</field>
      <field type="float" name="offset_z" units="m">Commanded offset down.</field>
      <field type="float" name="vx_cmd" units="m/s">Velocity the flocking rules command, north.</field>
      <field type="float" name="vy_cmd" units="m/s">Velocity the flocking rules command, east.</field>
      <field type="float" name="vz_cmd" units="m/s">Velocity the flocking rules command, down.</field>
      <field type="uint16_t" name="lost_frames">Relay frames missed since flock mode was entered (from seq gaps).</field>
      <field type="uint8_t" name="neighbors_seen">Valid neighbours in the last relay frame.</field>
      <field type="uint8_t" name="neighbors_stale">Neighbours dropped as older than the staleness limit.</field>
      <field type="uint8_t" name="reference" enum="US_FLOCK_REFERENCE">What the offset is measured from.</field>
      <field type="uint8_t" name="leader_sysid">Leader system id, 0 for the centroid.</field>
      <extensions/>
      <field type="uint8_t" name="state" enum="US_FLOCK_STATE">What the flock mode is doing.</field>
      <field type="float" name="data_age" units="s">Age of the oldest fresh neighbour's data; NaN when there is none.</field>
      <field type="float" name="offset_error" units="m">Distance from reference + offset; NaN in free flocking.</field>
    </message>
    <message id="43102" name="US_FLOCK_PARAMS">
      <description>The flocking rule parameters, all at once. GCS to vehicle (target_system 0: every vehicle) sets them, through the same parameter registry that PARAM_SET writes; a vehicle answers with its values in the same message, and sends it when asked with MAV_CMD_REQUEST_MESSAGE. A message with any value out of range or NaN changes nothing and is answered with STATUSTEXT.</description>
      <field type="float" name="separation_weight">Weight of the separation rule.</field>
      <field type="float" name="alignment_weight">Weight of the alignment (velocity matching) rule.</field>
      <field type="float" name="cohesion_weight">Weight of the cohesion rule.</field>
      <field type="float" name="offset_weight">Weight of the navigation feedback towards reference + offset.</field>
      <field type="float" name="separation_radius" units="m">Neighbours closer than this repel.</field>
      <field type="float" name="neighbor_radius" units="m">Neighbours farther than this are ignored.</field>
      <field type="float" name="max_speed" units="m/s">Speed limit of the flocking velocity command.</field>
      <field type="float" name="stale_timeout" units="s">A neighbour older than this is dropped.</field>
      <field type="uint8_t" name="target_system">System id of the vehicle, 0 for all.</field>
      <field type="uint8_t" name="target_component">Component id, 0 for all.</field>
    </message>
    <message id="43103" name="US_HAL_FRAME">
      <description>HAL, MCU (or simulator) to autopilot: closes one sensor frame. The frame's HIL_SENSOR and DISTANCE_SENSOR precede it in the same datagram or serial burst, stamped with the same time_usec. The autopilot answers every US_HAL_FRAME with one HIL_ACTUATOR_CONTROLS carrying the same time_usec (controls[0] upper motor 0..1, [1] lower motor 0..1, [2] roll servo -1..1, [3] pitch servo -1..1); a lockstep simulator steps only then.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of this frame (sim time in SITL).</field>
      <field type="uint32_t" name="frame">Frame counter, +1 per frame.</field>
      <field type="float" name="rotor_speed_upper" units="rad/s">Upper rotor speed from its encoder.</field>
      <field type="float" name="rotor_speed_lower" units="rad/s">Lower rotor speed from its encoder.</field>
      <field type="float" name="battery_voltage" units="V">Battery terminal voltage.</field>
      <field type="float" name="battery_current" units="A">Battery current drawn.</field>
      <field type="uint8_t" name="sensors" enum="US_HAL_SENSORS" display="bitmask">Which readings this frame carries.</field>
      <field type="uint8_t" name="version">HAL message-set version (1).</field>
    </message>
  </messages>
</mavlink>
