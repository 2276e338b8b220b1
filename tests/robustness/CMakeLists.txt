# Robustness: hostile input to a real occ4d-server over DDS. (Created minimal by the
# robust-clients branch for test_hostile_requests; the robust-frames branch owns this file and
# adds the frame corpus, fuzz targets and sanitizer runs.)
occ4d_add_test(test_hostile_requests
  SOURCES test_hostile_requests.cpp
  LIBS occ4d::client occ4d_box_scene occ4d::transport
  DEFINITIONS OCC4D_SERVER_EXE="$<TARGET_FILE:occ4d-server>")
add_dependencies(test_hostile_requests occ4d-server)
