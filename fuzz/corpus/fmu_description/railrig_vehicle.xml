<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="railrig vehicle"
  description="railrig's lateral railway vehicle: 17-DOF multi-body model, track irregularity, semi-active lateral actuators, sensors; 1 kHz"
  generationTool="railrig plant-emulator 0.1.0"
  instantiationToken="{railrig-vehicle-3c1d2a7e-v1}"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="railrig_vehicle"
    canHandleVariableCommunicationStepSize="true"
    fixedInternalStepSize="0.001"
    canBeInstantiatedOnlyOncePerProcess="false"/>
  <UnitDefinitions>
    <Unit name="A"/>
    <Unit name="N"/>
    <Unit name="m"/>
    <Unit name="m/s"/>
    <Unit name="m/s2"/>
    <Unit name="rad/s"/>
    <Unit name="rad/s2"/>
    <Unit name="s"/>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="60.0" stepSize="0.001"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="speed_m_per_s" valueReference="1" causality="parameter" variability="fixed" unit="m/s" start="83.333333" description="Running speed"/>
    <String name="track" valueReference="2" causality="parameter" variability="fixed" description="Track: low, high, straight, step:AMP_M@AT_M, bump:AMP_M,LEN_M@AT_M, sine:AMP_M,WAVELENGTH_M">
      <Start value="low"/>
    </String>
    <UInt64 name="track_seed" valueReference="3" causality="parameter" variability="fixed" start="1" description="Seed of the random track"/>
    <UInt64 name="noise_seed" valueReference="4" causality="parameter" variability="fixed" start="1" description="Seed of the sensor noise"/>
    <Float64 name="duration_s" valueReference="5" causality="parameter" variability="fixed" unit="s" start="60.0" description="Longest run the generated track must cover"/>
    <Float64 name="damper_current_front_a" valueReference="10" causality="input" variability="continuous" unit="A" start="0" description="Coil current command, front lateral MR damper"/>
    <Float64 name="damper_current_rear_a" valueReference="11" causality="input" variability="continuous" unit="A" start="0" description="Coil current command, rear lateral MR damper"/>
    <Float64 name="body_accel_front_mps2" valueReference="20" causality="output" variability="continuous" unit="m/s2" description="Sensor: car-body lateral acceleration above the front bogie"/>
    <Float64 name="bogie_accel_front_mps2" valueReference="21" causality="output" variability="continuous" unit="m/s2" description="Sensor: front bogie frame lateral acceleration"/>
    <Float64 name="lat_stroke_front_m" valueReference="22" causality="output" variability="continuous" unit="m" description="Sensor: front lateral damper stroke"/>
    <Float64 name="roll_stroke_front_m" valueReference="23" causality="output" variability="continuous" unit="m" description="Sensor: roll stroke at the front bogie"/>
    <Float64 name="body_accel_rear_mps2" valueReference="24" causality="output" variability="continuous" unit="m/s2" description="Sensor: car-body lateral acceleration above the rear bogie"/>
    <Float64 name="bogie_accel_rear_mps2" valueReference="25" causality="output" variability="continuous" unit="m/s2" description="Sensor: rear bogie frame lateral acceleration"/>
    <Float64 name="lat_stroke_rear_m" valueReference="26" causality="output" variability="continuous" unit="m" description="Sensor: rear lateral damper stroke"/>
    <Float64 name="body_roll_rate_radps" valueReference="27" causality="output" variability="continuous" unit="rad/s" description="Sensor: car-body roll rate"/>
    <Float64 name="body_lateral_accel_mps2" valueReference="30" causality="output" variability="continuous" unit="m/s2" description="Truth: car-body lateral acceleration at the CG"/>
    <Float64 name="body_lateral_accel_front_mps2" valueReference="31" causality="output" variability="continuous" unit="m/s2" description="Truth: car-body lateral acceleration above the front bogie"/>
    <Float64 name="body_lateral_accel_rear_mps2" valueReference="32" causality="output" variability="continuous" unit="m/s2" description="Truth: car-body lateral acceleration above the rear bogie"/>
    <Float64 name="body_yaw_accel_radps2" valueReference="33" causality="output" variability="continuous" unit="rad/s2" description="Truth: car-body yaw acceleration"/>
    <Float64 name="body_roll_accel_radps2" valueReference="34" causality="output" variability="continuous" unit="rad/s2" description="Truth: car-body roll acceleration"/>
    <Float64 name="damper_current_measured_front_a" valueReference="40" causality="output" variability="continuous" unit="A" description="Front MR damper coil current"/>
    <Float64 name="damper_current_measured_rear_a" valueReference="41" causality="output" variability="continuous" unit="A" description="Rear MR damper coil current"/>
    <Float64 name="actuator_force_measured_front_n" valueReference="42" causality="output" variability="continuous" unit="N" description="Force of the front actuator on the car body"/>
    <Float64 name="actuator_force_measured_rear_n" valueReference="43" causality="output" variability="continuous" unit="N" description="Force of the rear actuator on the car body"/>
    <Float64 name="actuator_saturated_front" valueReference="44" causality="output" variability="continuous" description="1 while the front actuator is at its force or rate limit"/>
    <Float64 name="actuator_saturated_rear" valueReference="45" causality="output" variability="continuous" description="1 while the rear actuator is at its force or rate limit"/>
    <Float64 name="bogie_lateral_accel_front_mps2" valueReference="50" causality="output" variability="continuous" unit="m/s2" description="Truth: front bogie frame lateral acceleration"/>
    <Float64 name="bogie_lateral_accel_rear_mps2" valueReference="51" causality="output" variability="continuous" unit="m/s2" description="Truth: rear bogie frame lateral acceleration"/>
    <Float64 name="wheelset_offset_1_m" valueReference="52" causality="output" variability="continuous" unit="m" description="Truth: wheelset 1 (leading) lateral offset from the track centreline"/>
    <Float64 name="wheelset_offset_2_m" valueReference="53" causality="output" variability="continuous" unit="m" description="Truth: wheelset 2 lateral offset"/>
    <Float64 name="wheelset_offset_3_m" valueReference="54" causality="output" variability="continuous" unit="m" description="Truth: wheelset 3 lateral offset"/>
    <Float64 name="wheelset_offset_4_m" valueReference="55" causality="output" variability="continuous" unit="m" description="Truth: wheelset 4 lateral offset"/>
    <Float64 name="track_shift_1_n" valueReference="56" causality="output" variability="continuous" unit="N" description="Truth: wheelset 1 track-shift force"/>
    <Float64 name="track_shift_2_n" valueReference="57" causality="output" variability="continuous" unit="N" description="Truth: wheelset 2 track-shift force"/>
    <Float64 name="track_shift_3_n" valueReference="58" causality="output" variability="continuous" unit="N" description="Truth: wheelset 3 track-shift force"/>
    <Float64 name="track_shift_4_n" valueReference="59" causality="output" variability="continuous" unit="N" description="Truth: wheelset 4 track-shift force"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="20"/>
    <Output valueReference="21"/>
    <Output valueReference="22"/>
    <Output valueReference="23"/>
    <Output valueReference="24"/>
    <Output valueReference="25"/>
    <Output valueReference="26"/>
    <Output valueReference="27"/>
    <Output valueReference="30"/>
    <Output valueReference="31"/>
    <Output valueReference="32"/>
    <Output valueReference="33"/>
    <Output valueReference="34"/>
    <Output valueReference="40"/>
    <Output valueReference="41"/>
    <Output valueReference="42"/>
    <Output valueReference="43"/>
    <Output valueReference="44"/>
    <Output valueReference="45"/>
    <Output valueReference="50"/>
    <Output valueReference="51"/>
    <Output valueReference="52"/>
    <Output valueReference="53"/>
    <Output valueReference="54"/>
    <Output valueReference="55"/>
    <Output valueReference="56"/>
    <Output valueReference="57"/>
    <Output valueReference="58"/>
    <Output valueReference="59"/>
    <InitialUnknown valueReference="20"/>
    <InitialUnknown valueReference="21"/>
    <InitialUnknown valueReference="22"/>
    <InitialUnknown valueReference="23"/>
    <InitialUnknown valueReference="24"/>
    <InitialUnknown valueReference="25"/>
    <InitialUnknown valueReference="26"/>
    <InitialUnknown valueReference="27"/>
    <InitialUnknown valueReference="30"/>
    <InitialUnknown valueReference="31"/>
    <InitialUnknown valueReference="32"/>
    <InitialUnknown valueReference="33"/>
    <InitialUnknown valueReference="34"/>
    <InitialUnknown valueReference="40"/>
    <InitialUnknown valueReference="41"/>
    <InitialUnknown valueReference="42"/>
    <InitialUnknown valueReference="43"/>
    <InitialUnknown valueReference="44"/>
    <InitialUnknown valueReference="45"/>
    <InitialUnknown valueReference="50"/>
    <InitialUnknown valueReference="51"/>
    <InitialUnknown valueReference="52"/>
    <InitialUnknown valueReference="53"/>
    <InitialUnknown valueReference="54"/>
    <InitialUnknown valueReference="55"/>
    <InitialUnknown valueReference="56"/>
    <InitialUnknown valueReference="57"/>
    <InitialUnknown valueReference="58"/>
    <InitialUnknown valueReference="59"/>
  </ModelStructure>
</fmiModelDescription>
