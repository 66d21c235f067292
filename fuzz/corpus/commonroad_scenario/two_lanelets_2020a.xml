<?xml version="1.0" encoding="UTF-8"?>
<commonRoad commonRoadVersion="2020a" benchmarkID="ZAM_Test-1_1_T-1" timeStepSize="0.1" date="2020-01-01" author="a" affiliation="b" source="c">
  <location><geoNameId>-999</geoNameId><gpsLatitude>999</gpsLatitude><gpsLongitude>999</gpsLongitude></location>
  <scenarioTags><urban/></scenarioTags>
  <lanelet id="1">
    <leftBound><point><x>0</x><y>2</y></point><point><x>10</x><y>2</y></point></leftBound>
    <rightBound><point><x>0</x><y>-2</y></point><point><x>10</x><y>-2</y></point></rightBound>
    <successor ref="2"/>
    <laneletType>urban</laneletType>
    <trafficSignRef ref="10"/>
  </lanelet>
  <lanelet id="2">
    <leftBound><point><x>10</x><y>2</y></point><point><x>20</x><y>2</y></point></leftBound>
    <rightBound><point><x>10</x><y>-2</y></point><point><x>20</x><y>-2</y></point></rightBound>
    <predecessor ref="1"/>
    <laneletType>urban</laneletType>
  </lanelet>
  <trafficSign id="10">
    <trafficSignElement><trafficSignID>274</trafficSignID><additionalValue>13.9</additionalValue></trafficSignElement>
  </trafficSign>
  <staticObstacle id="20">
    <type>parkedVehicle</type>
    <shape><rectangle><length>4.5</length><width>2</width></rectangle></shape>
    <initialState><position><point><x>15</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>
  </staticObstacle>
  <dynamicObstacle id="21">
    <type>car</type>
    <shape><rectangle><length>4.5</length><width>2</width></rectangle></shape>
    <initialState><position><point><x>1</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>5</exact></velocity></initialState>
    <trajectory>
      <state><position><point><x>1.5</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>1</exact></time><velocity><exact>5</exact></velocity></state>
    </trajectory>
  </dynamicObstacle>
  <planningProblem id="30">
    <initialState><position><point><x>0</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>8</exact></velocity><yawRate><exact>0</exact></yawRate><slipAngle><exact>0</exact></slipAngle></initialState>
    <goalState><position><lanelet ref="2"/></position><time><intervalStart>10</intervalStart><intervalEnd>20</intervalEnd></time></goalState>
  </planningProblem>
</commonRoad>
