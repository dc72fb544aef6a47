<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="fatigue_3ccr" guid="{6d0f3f6e-0b7c-4c8e-9a52-1f0a6c1b0002}"
  description="Three-Compartment Controller fatigue model with rest recovery (Xia &amp; Frey-Law 2008, Looft 2018)"
  generationTool="fatigue-auction fmus/build.py" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="fatigue_3ccr" completedIntegratorStepNotNeeded="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="shell.c"/>
      <File name="fmi2.c"/>
      <File name="model.c"/>
    </SourceFiles>
  </ModelExchange>
  <CoSimulation modelIdentifier="fatigue_3ccr" canHandleVariableCommunicationStepSize="true"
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
  <TypeDefinitions>
    <SimpleType name="Region">
      <Enumeration>
        <Item name="custom" value="0"/>
        <Item name="shoulder" value="1"/>
        <Item name="elbow" value="2"/>
        <Item name="grip" value="3"/>
        <Item name="trunk" value="4"/>
        <Item name="knee" value="5"/>
        <Item name="ankle" value="6"/>
        <Item name="general" value="7"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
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
    <!-- 7 --><ScalarVariable name="MA" valueReference="7" causality="output" variability="continuous" initial="calculated" description="active motor units, fraction">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="MR" valueReference="8" causality="output" variability="continuous" initial="calculated" description="resting motor units, fraction">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="MF" valueReference="9" causality="output" variability="continuous" initial="calculated" description="fatigued motor units, fraction">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="region" valueReference="10" causality="parameter" variability="fixed" description="Frey-Law 2012 body-region preset for F, R, r; custom uses the F, R, r parameters">
      <Enumeration declaredType="Region" start="7"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="F" valueReference="11" causality="parameter" variability="fixed" description="fatigue rate (used when region = custom)">
      <Real unit="1/s" start="0.0097"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="R" valueReference="12" causality="parameter" variability="fixed" description="recovery rate (used when region = custom)">
      <Real unit="1/s" start="0.00091"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="r" valueReference="13" causality="parameter" variability="fixed" description="rest recovery multiplier (used when region = custom)">
      <Real unit="1" start="15"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="LD" valueReference="14" causality="parameter" variability="fixed" description="controller gain, development of force">
      <Real unit="1/s" start="10"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="LR" valueReference="15" causality="parameter" variability="fixed" description="controller gain, relaxation">
      <Real unit="1/s" start="10"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="MF_start" valueReference="16" causality="parameter" variability="fixed" description="initial fatigued fraction MF(0)">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="fatigue_offset" valueReference="17" causality="parameter" variability="fixed" description="persistent fatigue: fatigue = offset + (1 - offset) * MF">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="rest_threshold" valueReference="18" causality="parameter" variability="fixed" description="TL at or below this counts as rest">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="F_effective" valueReference="19" causality="calculatedParameter" variability="fixed" initial="calculated" description="fatigue rate in use">
      <Real unit="1/s"/>
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="R_effective" valueReference="20" causality="calculatedParameter" variability="fixed" initial="calculated" description="recovery rate in use">
      <Real unit="1/s"/>
    </ScalarVariable>
    <!-- 21 --><ScalarVariable name="r_effective" valueReference="21" causality="calculatedParameter" variability="fixed" initial="calculated" description="rest multiplier in use">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 22 --><ScalarVariable name="rate_scale" valueReference="22" causality="parameter" variability="fixed" description="multiplies the fatigue rate F (recovery unchanged); must be &gt; 0">
      <Real unit="1" start="1"/>
    </ScalarVariable>
    <!-- 23 --><ScalarVariable name="der(MA)" valueReference="23" causality="local" variability="continuous" initial="calculated" description="time derivative of MA (active motor units), for Model Exchange">
      <Real unit="1/s" derivative="7"/>
    </ScalarVariable>
    <!-- 24 --><ScalarVariable name="der(MF)" valueReference="24" causality="local" variability="continuous" initial="calculated" description="time derivative of MF (fatigued motor units), for Model Exchange">
      <Real unit="1/s" derivative="9"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
    </Outputs>
    <Derivatives>
      <Unknown index="23"/>
      <Unknown index="24"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
