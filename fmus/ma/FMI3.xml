<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="fatigue_ma" instantiationToken="{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0003}"
  description="dynamic muscle fatigue model of Ma et al. 2009 with recovery (Ma 2010 form)"
  generationTool="fatigue-auction fmus/build.py" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="fatigue_ma" needsCompletedIntegratorStep="false"
    canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="fatigue_ma" canHandleVariableCommunicationStepSize="true"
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
    <Float64 name="k" valueReference="7" causality="parameter" variability="fixed" unit="1/s" start="0.016666666666666666" description="fatigue rate (1 per minute)"/>
    <Float64 name="R_recovery" valueReference="8" causality="parameter" variability="fixed" unit="1/s" start="0.01365" description="recovery rate at rest"/>
    <Float64 name="fatigue_start" valueReference="9" causality="parameter" variability="fixed" unit="1" start="0" description="initial fatigue 1 - Fcem/MVC"/>
    <Float64 name="rest_threshold" valueReference="10" causality="parameter" variability="fixed" unit="1" start="0" description="TL at or below this counts as rest"/>
    <Float64 name="fatigue_offset" valueReference="11" causality="parameter" variability="fixed" unit="1" start="0" description="persistent fatigue: fatigue = offset + (1 - offset) * (1 - Fcem/MVC)"/>
    <Float64 name="rate_scale" valueReference="12" causality="parameter" variability="fixed" unit="1" start="1" description="multiplies the fatigue rate k (recovery unchanged); must be &gt; 0"/>
    <Float64 name="der(residual_capacity)" valueReference="13" causality="local" variability="continuous" initial="calculated" derivative="4" unit="1/s"
      description="time derivative of residual_capacity (residual capacity), for Model Exchange"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3"/>
    <Output valueReference="4"/>
    <Output valueReference="5"/>
    <Output valueReference="6"/>
    <ContinuousStateDerivative valueReference="13"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="13"/>
  </ModelStructure>
</fmiModelDescription>
