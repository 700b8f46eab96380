<linden_avatar><mesh type="headMesh" lod="0" file_name="avatar_head.llm"><param id="7" name="Pop" value_min="-1e308" value_max="1e308"><param_morph/></param></mesh></linden_avatar>
