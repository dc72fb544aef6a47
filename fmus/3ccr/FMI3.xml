<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="fatigue_3ccr" instantiationToken="{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0002}"
  description="Three-Compartment Controller fatigue model with rest recovery (Xia &amp; Frey-Law 2008, Looft 2018)"
  generationTool="fatigue-auction fmus/build.py" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="fatigue_3ccr" needsCompletedIntegratorStep="false"
    canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="fatigue_3ccr" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" providesIntermediateUpdate="false"
    canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="1/s">
      <BaseUnit s="-1"/>
    </Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Region">
      <Item name="custom" value="0"/>
      <Item name="shoulder" value="1"/>
      <Item name="elbow" value="2"/>
      <Item name="grip" value="3"/>
      <Item name="trunk" value="4"/>
      <Item name="knee" value="5"/>
      <Item name="ankle" value="6"/>
      <Item name="general" value="7"/>
    </EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents"/>
    <Category name="logStatusWarning"/>
    <Category name="logStatusError"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="60" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="TL" valueReference="1" causality="input" variability="continuous" unit="1" start="0" description="target load, fraction of maximum voluntary contraction [0, 1]"/>
    <Boolean name="rest" valueReference="2" causality="input" variability="discrete" start="false" description="explicit rest flag: the operator rests whatever TL says"/>
    <Float64 name="fatigue" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="1" description="fatigue, 0 fresh .. 1 exhausted"/>
    <Float64 name="residual_capacity" valueReference="4" causality="output" variability="continuous" initial="calculated" unit="1" description="strength available now, fraction of fresh MVC"/>
    <Boolean name="failure" valueReference="5" causality="output" variability="discrete" initial="calculated" description="task failure: residual capacity below the load"/>
    <Float64 name="endurance_time_remaining" valueReference="6" causality="output" variability="continuous" initial="calculated" unit="s" description="time to failure if the current load were held (1e9 s when it never fails)"/>
    <Float64 name="MA" valueReference="7" causality="output" variability="continuous" initial="calculated" unit="1" description="active motor units, fraction"/>
    <Float64 name="MR" valueReference="8" causality="output" variability="continuous" initial="calculated" unit="1" description="resting motor units, fraction"/>
    <Float64 name="MF" valueReference="9" causality="output" variability="continuous" initial="calculated" unit="1" description="fatigued motor units, fraction"/>
    <Enumeration name="region" valueReference="10" causality="parameter" variability="fixed" start="7" declaredType="Region" description="Frey-Law 2012 body-region preset for F, R, r; custom uses the F, R, r parameters"/>
    <Float64 name="F" valueReference="11" causality="parameter" variability="fixed" unit="1/s" start="0.0097" description="fatigue rate (used when region = custom)"/>
    <Float64 name="R" valueReference="12" causality="parameter" variability="fixed" unit="1/s" start="0.00091" description="recovery rate (used when region = custom)"/>
    <Float64 name="r" valueReference="13" causality="parameter" variability="fixed" unit="1" start="15" description="rest recovery multiplier (used when region = custom)"/>
    <Float64 name="LD" valueReference="14" causality="parameter" variability="fixed" unit="1/s" start="10" description="controller gain, development of force"/>
    <Float64 name="LR" valueReference="15" causality="parameter" variability="fixed" unit="1/s" start="10" description="controller gain, relaxation"/>
    <Float64 name="MF_start" valueReference="16" causality="parameter" variability="fixed" unit="1" start="0" description="initial fatigued fraction MF(0)"/>
    <Float64 name="fatigue_offset" valueReference="17" causality="parameter" variability="fixed" unit="1" start="0" description="persistent fatigue: fatigue = offset + (1 - offset) * MF"/>
    <Float64 name="rest_threshold" valueReference="18" causality="parameter" variability="fixed" unit="1" start="0" description="TL at or below this counts as rest"/>
    <Float64 name="F_effective" valueReference="19" causality="calculatedParameter" variability="fixed" initial="calculated" unit="1/s" description="fatigue rate in use"/>
    <Float64 name="R_effective" valueReference="20" causality="calculatedParameter" variability="fixed" initial="calculated" unit="1/s" description="recovery rate in use"/>
    <Float64 name="r_effective" valueReference="21" causality="calculatedParameter" variability="fixed" initial="calculated" unit="1" description="rest multiplier in use"/>
    <Float64 name="rate_scale" valueReference="22" causality="parameter" variability="fixed" unit="1" start="1" description="multiplies the fatigue rate F (recovery unchanged); must be &gt; 0"/>
    <Float64 name="der(MA)" valueReference="23" causality="local" variability="continuous" initial="calculated" derivative="7" unit="1/s"
      description="time derivative of MA (active motor units), for Model Exchange"/>
    <Float64 name="der(MF)" valueReference="24" causality="local" variability="continuous" initial="calculated" derivative="9" unit="1/s"
      description="time derivative of MF (fatigued motor units), for Model Exchange"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3"/>
    <Output valueReference="4"/>
    <Output valueReference="5"/>
    <Output valueReference="6"/>
    <Output valueReference="7"/>
    <Output valueReference="8"/>
    <Output valueReference="9"/>
    <ContinuousStateDerivative valueReference="23"/>
    <ContinuousStateDerivative valueReference="24"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="9"/>
    <InitialUnknown valueReference="19"/>
    <InitialUnknown valueReference="20"/>
    <InitialUnknown valueReference="21"/>
    <InitialUnknown valueReference="23"/>
    <InitialUnknown valueReference="24"/>
  </ModelStructure>
</fmiModelDescription>
