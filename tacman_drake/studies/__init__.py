"""Study rigs beside the core package: the δ0 slip test (``slip``) and the FEM pad cross-check
(``fem``). They use the station's gripper and gel; nothing in the core imports them."""
