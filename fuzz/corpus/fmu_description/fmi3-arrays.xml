<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="arrays" instantiationToken="{t}">
  <ModelExchange modelIdentifier="arrays"/>
  <CoSimulation modelIdentifier="arrays" fixedInternalStepSize="0.001"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="tunable" start="3"/>
    <Float64 name="A" valueReference="2" causality="parameter" variability="tunable" start="1 0 0 0 1 0 0 0 1">
      <Dimension valueReference="1"/><Dimension start="3"/>
    </Float64>
    <Float64 name="y" valueReference="3" causality="output"><Dimension valueReference="1"/><Alias name="y_alias"/></Float64>
  </ModelVariables>
  <Annotations><Annotation type="com.example"><x/></Annotation></Annotations>
</fmiModelDescription>
