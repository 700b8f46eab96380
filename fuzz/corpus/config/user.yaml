fit:
  solver: gd
ingest:
  min_images: 3
