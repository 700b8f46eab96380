<?xml version="1.0" encoding="US-ASCII" standalone="yes"?>
<linden_avatar version="2.0" wearable_definition_version="22">
  <skeleton file_name="avatar_skeleton.xml">
    <param id="682" group="0" name="Head Size" label="Head Size" wearable="shape"
        edit_group="shape_head" value_min="-.25" value_max=".10" value_default="0">
      <param_skeleton>
        <bone name="mHead" scale="0.15 0.15 0.15" offset="0 0 0.005"/>
        <bone name="mSkull" scale="0 0 0" offset="0 0 0.01"/>
      </param_skeleton>
    </param>
  </skeleton>
  <mesh type="headMesh" lod="0" file_name="avatar_head.llm" min_pixel_width="320">
    <param id="1" group="1" sex="female" name="Big_Brow" value_min="-.3" value_max="2">
      <param_morph/>
    </param>
    <param id="2" group="0" name="Nose_Big_Out" label="Nose Size" edit_group="shape_nose"
        edit_group_order="1.5" value_min="-0.8" value_max="2.5" value_default="7">
      <param_morph/>
    </param>
  </mesh>
  <mesh type="headMesh" lod="1" file_name="avatar_head_1.llm" reference="avatar_head.llm"/>
  <driver_parameters>
    <param id="193" group="0" name="Head Shape" value_min="0" value_max="1" value_default=".5">
      <param_driver>
        <driven id="1" min1="0" max1="0" max2="0" min2=".5"/>
        <driven id="2" min1=".5" max1="1" max2="1" min2="1"/>
      </param_driver>
    </param>
    <param id="80" group="0" sex="male" name="male" value_min="0" value_max="1">
      <param_driver><driven id="2"/></param_driver>
    </param>
  </driver_parameters>
</linden_avatar>
