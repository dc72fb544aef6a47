<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="fatigue_ma" guid="{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0003}"
  description="dynamic muscle fatigue model of Ma et al. 2009 with recovery (Ma 2010 form)"
  generationTool="fatigue-auction fmus/build.py" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="fatigue_ma" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="shell.c"/>
      <File name="fmi2.c"/>
      <File name="model.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="fatigue_ma" canHandleVariableCommunicationStepSize="true"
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
    <!-- 7 --><ScalarVariable name="k" valueReference="7" causality="parameter" variability="fixed" description="fatigue rate (1 per minute)">
      <Real unit="1/s" start="0.016666666666666666"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="R_recovery" valueReference="8" causality="parameter" variability="fixed" description="recovery rate at rest">
      <Real unit="1/s" start="0.01365"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="fatigue_start" valueReference="9" causality="parameter" variability="fixed" description="initial fatigue 1 - Fcem/MVC">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="rest_threshold" valueReference="10" causality="parameter" variability="fixed" description="TL at or below this counts as rest">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="fatigue_offset" valueReference="11" causality="parameter" variability="fixed" description="persistent fatigue: fatigue = offset + (1 - offset) * (1 - Fcem/MVC)">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="rate_scale" valueReference="12" causality="parameter" variability="fixed" description="multiplies the fatigue rate k (recovery unchanged); must be &gt; 0">
      <Real unit="1" start="1"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="der(residual_capacity)" valueReference="13" causality="local" variability="continuous" initial="calculated" description="time derivative of residual_capacity (residual capacity), for Model Exchange">
      <Real unit="1/s" derivative="4"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
    </Outputs>
    <Derivatives>
      <Unknown index="13"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
