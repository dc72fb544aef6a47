<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="fatigue_linear" guid="{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0001}"
  description="linear fatigue (Urrea 2025): f = min(1, f0 + k * working time)"
  generationTool="fatigue-auction fmus/build.py" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="fatigue_linear" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="shell.c"/>
      <File name="fmi2.c"/>
      <File name="model.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="fatigue_linear" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="shell.c"/>
      <File name="fmi2.c"/>
      <File name="model.c"/>
    </SourceFiles>
  </CoSimulation>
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
    <!-- 1 --><ScalarVariable name="TL" valueReference="1" causality="input" variability="continuous" description="target load, fraction of maximum voluntary contraction [0, 1]">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="rest" valueReference="2" causality="input" variability="discrete" description="explicit rest flag: the operator rests whatever TL says">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="fatigue" valueReference="3" causality="output" variability="continuous" initial="calculated" description="fatigue, 0 fresh .. 1 exhausted">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="residual_capacity" valueReference="4" causality="output" variability="continuous" initial="calculated" description="strength available now, fraction of fresh MVC">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="failure" valueReference="5" causality="output" variability="discrete" initial="calculated" description="task failure: residual capacity below the load">
      <Boolean/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="endurance_time_remaining" valueReference="6" causality="output" variability="continuous" initial="calculated" description="time to failure if the current load were held (1e9 s when it never fails)">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="working_time" valueReference="7" causality="output" variability="continuous" initial="calculated" description="accumulated time under load">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="k" valueReference="8" causality="parameter" variability="fixed" description="fatigue rate while working">
      <Real unit="1/s" start="0.005"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="fatigue_start" valueReference="9" causality="parameter" variability="fixed" description="initial fatigue f0">
      <Real unit="1" start="0.2"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="rest_threshold" valueReference="10" causality="parameter" variability="fixed" description="TL at or below this counts as rest">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="rate_scale" valueReference="11" causality="parameter" variability="fixed" description="multiplies the fatigue rate k (recovery unchanged); must be &gt; 0">
      <Real unit="1" start="1"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="der(working_time)" valueReference="12" causality="local" variability="continuous" initial="calculated" description="time derivative of working_time (accumulated time under load), for Model Exchange">
      <Real unit="1" derivative="7"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
    </Outputs>
    <Derivatives>
      <Unknown index="12"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="12"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
