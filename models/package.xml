<?xml version="1.0"?>
<package format="2">
  <name>drake_dmp</name>
  <version>0.1.0</version>
  <description>drake_dmp models: scene (table, cylinders) and grasp data.</description>
  <maintainer email="none@example.com">drake_dmp</maintainer>
  <license>BSD-3-Clause</license>
</package>
