<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="fatigue_linear" instantiationToken="{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0001}"
  description="linear fatigue (Urrea 2025): f = min(1, f0 + k * working time)"
  generationTool="fatigue-auction fmus/build.py" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="fatigue_linear" needsCompletedIntegratorStep="false"
    canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="fatigue_linear" canHandleVariableCommunicationStepSize="true"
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
    <Float64 name="working_time" valueReference="7" causality="output" variability="continuous" initial="calculated" unit="s" description="accumulated time under load"/>
    <Float64 name="k" valueReference="8" causality="parameter" variability="fixed" unit="1/s" start="0.005" description="fatigue rate while working"/>
    <Float64 name="fatigue_start" valueReference="9" causality="parameter" variability="fixed" unit="1" start="0.2" description="initial fatigue f0"/>
    <Float64 name="rest_threshold" valueReference="10" causality="parameter" variability="fixed" unit="1" start="0" description="TL at or below this counts as rest"/>
    <Float64 name="rate_scale" valueReference="11" causality="parameter" variability="fixed" unit="1" start="1" description="multiplies the fatigue rate k (recovery unchanged); must be &gt; 0"/>
    <Float64 name="der(working_time)" valueReference="12" causality="local" variability="continuous" initial="calculated" derivative="7" unit="1"
      description="time derivative of working_time (accumulated time under load), for Model Exchange"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3"/>
    <Output valueReference="4"/>
    <Output valueReference="5"/>
    <Output valueReference="6"/>
    <Output valueReference="7"/>
    <ContinuousStateDerivative valueReference="12"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="12"/>
  </ModelStructure>
</fmiModelDescription>
