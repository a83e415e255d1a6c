<?xml version="1.0" encoding="UTF-8"?>
<!-- A hand-written description exercising legal content that strict parsers trip over. -->
<fmiModelDescription
  xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  fmiVersion="2.0"
  modelName="Full &amp; &lt;Complete&gt;"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="A &quot;test&quot; model &#x263A;"
  author="Someone"
  version="1.2"
  copyright="(c) nobody"
  license="MIT"
  generationTool="by hand"
  generationDateAndTime="2024-01-01T00:00:00Z"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="FullModel"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="1"
    maxOutputDerivativeOrder="2"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="full.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="rad">
      <BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Angle"><Real quantity="Angle" unit="rad"/></SimpleType>
    <SimpleType name="Mode">
      <Enumeration>
        <Item name="off" value="0" description="switched off"/>
        <Item name="on" value="1"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors"/>
    <Category name="logAll"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="25" tolerance="1e-6" stepSize="0.001"/>
  <VendorAnnotations>
    <Tool name="SomeTool">
      <anything xmlns="urn:vendor" weird="&lt;ok&gt;"><![CDATA[ <not> & markup ]]></anything>
    </Tool>
  </VendorAnnotations>
  <SomeVendorElement foo="bar"><Nested/></SomeVendorElement>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="u" valueReference="1" causality="input" description="input &amp; more"
                    canHandleMultipleSetPerTimeInstant="true">
      <Real start="0.5" unit="V" min="-50" max="50" nominal="10" quantity="Voltage" relativeQuantity="false"/>
      <Annotations>
        <Tool name="X"><stuff a="b"/></Tool>
      </Annotations>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="x" valueReference="2" causality="output" initial="exact">
      <Real start="-INF" declaredType="Angle" unit="rad"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="der(x)" valueReference="3" causality="local">
      <Real derivative="3"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="n" valueReference="0" causality="parameter" variability="fixed">
      <Integer start="+42" min="-7" max="100"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="flag" valueReference="0" causality="parameter" variability="tunable">
      <Annotations><Tool name="Y"/></Annotations>
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="label" valueReference="0" causality="parameter" variability="fixed">
      <String start="a &lt;b&gt; &amp; &quot;c&quot;"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="mode" valueReference="1" causality="parameter" variability="fixed">
      <Enumeration declaredType="Mode" start="1"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="y_all" valueReference="4" causality="output">
      <Real/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="count" valueReference="2" causality="output" variability="discrete">
      <Integer/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="c" valueReference="5" causality="calculatedParameter" variability="fixed">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="9"/>
      <Unknown index="10" dependencies="2 3" dependenciesKind="dependent fixed"/>
    </Outputs>
    <Derivatives>
      <Unknown index="4" dependencies="  2  3 "/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="9" dependencies="2 5"/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies="5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
