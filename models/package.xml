<?xml version="1.0"?>
<!-- The package's models, for Drake's PackageMap: package://tacman_drake/<path below this folder>
     (as manipulation/models/package.xml does for the manipulation course's models). -->
<package format="2">
  <name>tacman_drake</name>
  <version>0.1.0</version>
  <description>Models of tacman_drake: the Kinova-Gen3-class arm (gen3/), the gel-pad parallel
    gripper's default SDFormat (gripper/) and the default articulated objects (objects/).</description>
  <maintainer email="tacman-drake@example.invalid">tacman_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
