<?xml version="1.0" encoding="UTF-8"?>
<!-- The FMI 2.0 description of the C template (model.c): every variable in the order and with the value reference,
     type, causality and start value of model.c's table. The Makefile reads modelIdentifier and guid from here;
     give your controller its own of both (any new UUID for the guid) when you copy the template. -->
<fmiModelDescription fmiVersion="2.0" modelName="Controller"
    guid="b7a1a880-c001-4724-a817-b32844e8cc6e"
    description="sliding-mode equivalent control (eq. (16)) with an integral of sigma: the auv-cosim C controller template"
    generationTool="auv-cosim C template (hand-written)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Controller" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true"
      canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUstate="true"
      canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
    <Unit name="1"><BaseUnit/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="1/s2"><BaseUnit s="-2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusWarning" description="Log messages with fmi2Warning status."/>
    <Category name="logStatusDiscard" description="Log messages with fmi2Discard status."/>
    <Category name="logStatusError" description="Log messages with fmi2Error status."/>
    <Category name="logStatusFatal" description="Log messages with fmi2Fatal status."/>
    <Category name="logAll" description="Log all messages."/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="100.0" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="A11" valueReference="0" description="nominal model A[1,1] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A12" valueReference="1" description="nominal model A[1,2] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A13" valueReference="2" description="nominal model A[1,3] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A21" valueReference="3" description="nominal model A[2,1] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A22" valueReference="4" description="nominal model A[2,2] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A23" valueReference="5" description="nominal model A[2,3] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A31" valueReference="6" description="nominal model A[3,1] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A32" valueReference="7" description="nominal model A[3,2] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="A33" valueReference="8" description="nominal model A[3,3] of the plane (units of its state and input)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="B1" valueReference="9" description="nominal input matrix B[1]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="B2" valueReference="10" description="nominal input matrix B[2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="B3" valueReference="11" description="nominal input matrix B[3]" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="S1" valueReference="12" description="sliding surface sigma = S (x - x_r): S[1]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="S2" valueReference="13" description="sliding surface sigma = S (x - x_r): S[2]" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="S3" valueReference="14" description="sliding surface sigma = S (x - x_r): S[3]" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="K" valueReference="15" description="the rate sigma decays at" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="1/s"/>
    </ScalarVariable>
    <ScalarVariable name="Ki" valueReference="16" description="gain on the integral of sigma" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="1/s2"/>
    </ScalarVariable>
    <ScalarVariable name="u_limit" valueReference="17" description="u is clamped to +-u_limit [rad] (the fins' limit, 20 deg); must be positive" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.349" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="x1" valueReference="18" description="plant state x1 (steering: v [m/s]; diving: q [rad/s])" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="x2" valueReference="19" description="plant state x2 (steering: r [rad/s]; diving: theta [rad])" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="x3" valueReference="20" description="plant state x3 (steering: psi [rad]; diving: z [m], positive up)" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="x_r1" valueReference="21" description="reference of x1" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="x_r2" valueReference="22" description="reference of x2" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="x_r3" valueReference="23" description="reference of x3" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="dx_r1" valueReference="24" description="time derivative of x_r1" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="dx_r2" valueReference="25" description="time derivative of x_r2" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="dx_r3" valueReference="26" description="time derivative of x_r3" causality="input" variability="continuous">
      <Real start="0.0" unit="1"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="27" description="fin command (rudder or stern plane), held by the plant over the next step" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="28"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="28"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
