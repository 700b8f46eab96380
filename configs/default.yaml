ingest:
  min_images: 1
landmarks:
  backend: auto
reconstruct:
  x: 1
calibrate:
  x: 1
fit:
  solver: ceres
report:
  x: 1
model:
  path: ""
