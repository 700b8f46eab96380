# headfit default configuration: every option of every stage, with its
# default. A user file given with --config overrides these; --set
# stage.key=value overrides both. Unknown keys and wrong types are errors.

# ---- model (owned by models/) ----
model:
  # LAD: apply Head Size as a bone scale about the mHead pivot (spec step 5).
  lad_head_size_bone_scale: false
  # LAD: expose expression parameters (Express_*, Lipsync, Blink) for fitting.
  lad_include_expressions: false
  # LAD: avatar sex, a fixed choice that is not fitted: "female" or "male".
  lad_sex: "female"
  # Black-box models: seconds before one generator run is killed.
  command_timeout_s: 60.0
# ---- end model ----

# ---- ingest (owned by pipeline/) ----
ingest:
  # Fewer readable images than this is an error.
  min_images: 2
  # Images larger than this many pixels (width * height) are rejected.
  max_pixels: 100000000
  # Sensor width in mm used to convert an EXIF focal length to pixels when
  # the photo does not say (0 = unknown: only a 35 mm equivalent is used).
  sensor_width_mm: 0.0
# ---- end ingest ----

# ---- landmarks (owned by calibration/) ----
landmarks:
  # auto | dlib | file | truth
  backend: "auto"
# ---- end landmarks ----

# ---- reconstruct (owned by calibration/) ----
reconstruct:
  # Path or name of the COLMAP executable.
  colmap: "colmap"
# ---- end reconstruct ----

# ---- calibrate (owned by calibration/) ----
calibrate:
  # Weight of the 3D landmark term in the non-rigid step.
  landmark_weight: 1.0
# ---- end calibrate ----

# ---- fit (owned by fitting/) ----
fit:
  # gd | ceres | irls
  solver: "ceres"
# ---- end fit ----

# ---- report (owned by pipeline/) ----
report:
  # Width in pixels of the report's images.
  image_width: 800
# ---- end report ----
