<linden_avatar><mesh type="eyeBallLeftMesh" lod="0" file_name="avatar_eye.llm"><param id="7" name="Pop"><param_morph/></param></mesh></linden_avatar>
