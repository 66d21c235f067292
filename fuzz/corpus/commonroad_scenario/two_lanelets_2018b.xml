<?xml version="1.0" encoding="UTF-8"?>
<commonRoad commonRoadVersion="2018b" benchmarkID="ZAM_Test-1_1" timeStepSize="0.1" date="2020-01-01" author="a" affiliation="b" source="c">
  <lanelet id="1">
    <leftBound><point><x>0</x><y>2</y></point><point><x>10</x><y>2</y></point></leftBound>
    <rightBound><point><x>0</x><y>-2</y></point><point><x>10</x><y>-2</y></point></rightBound>
    <successor ref="2"/>
        <speedLimit>13.9</speedLimit>
  </lanelet>
  <lanelet id="2">
    <leftBound><point><x>10</x><y>2</y></point><point><x>20</x><y>2</y></point></leftBound>
    <rightBound><point><x>10</x><y>-2</y></point><point><x>20</x><y>-2</y></point></rightBound>
    <predecessor ref="1"/>
      </lanelet>
  <obstacle id="20">
    <role>static</role><type>parkedVehicle</type>
    <shape><rectangle><length>4.5</length><width>2</width></rectangle></shape>
    <initialState><position><point><x>15</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>
  </obstacle>
  <obstacle id="21">
    <role>dynamic</role><type>car</type>
    <shape><rectangle><length>4.5</length><width>2</width></rectangle></shape>
    <initialState><position><point><x>1</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>5</exact></velocity></initialState>
    <trajectory>
      <state><position><point><x>1.5</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>1</exact></time><velocity><exact>5</exact></velocity></state>
    </trajectory>
  </obstacle>
  <planningProblem id="30">
    <initialState><position><point><x>0</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>8</exact></velocity><yawRate><exact>0</exact></yawRate><slipAngle><exact>0</exact></slipAngle></initialState>
    <goalState><position><lanelet ref="2"/></position><time><intervalStart>10</intervalStart><intervalEnd>20</intervalEnd></time></goalState>
  </planningProblem>
</commonRoad>
